"""CARMEN reading and conversion to ROS 1 bags (mrslam.carmen, mrslam.cli.carmen_to_bag)."""
import gzip
import math
import os

import numpy as np
import pytest
import yaml

from mrslam import carmen
from mrslam.cli import carmen_to_bag
from mrslam.geometry import compose

SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data")


def _shared_head(tmp_path, rel, n_lines):
    """The first n_lines of ../shared/data/REL as a plain file in tmp_path (skip without the data)."""
    src = os.path.join(SHARED, rel)
    if not os.path.exists(src):
        pytest.skip("shared data not present")
    dst = str(tmp_path / (os.path.basename(rel).split(".")[0] + "_head.log"))
    opener = gzip.open if src.endswith(".gz") else open
    with opener(src, "rt") as f, open(dst, "w") as g:
        for i, line in enumerate(f):
            if i >= n_lines:
                break
            g.write(line)
    return dst


def test_parse_lines_and_bad_lines():
    rec = carmen.parse_line("FLASER 3 1.0 2.0 81.91 0.1 0.2 0.3 0.1 0.2 0.3 12.5 host 12.6")
    assert rec.ranges == [1.0, 2.0, 81.91] and rec.stamp == 12.5 and rec.odom == (0.1, 0.2, 0.3)
    assert carmen.flaser_geometry(181) == (-math.pi / 2, math.pi / 180)
    o = carmen.parse_line("ODOM 1 2 0.5 0.3 0.1 0 7.0 host 7.1")
    assert o.odom == (1.0, 2.0, 0.5) and o.stamp == 7.0
    assert carmen.parse_line("PARAM robot_x 1") is None
    with pytest.raises(ValueError):
        carmen.parse_line("FLASER 5 1.0 2.0")
    with pytest.raises(ValueError):
        carmen.parse_line("ODOM 1 2 x")


def _read_bag(path):
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    ts = get_typestore(Stores.ROS1_NOETIC)
    ts.register(get_types_from_msg(carmen_to_bag.TF_MSG, "tf2_msgs/msg/TFMessage"))
    out = {}
    with Reader(path) as r:
        for conn, t, raw in r.messages():
            out.setdefault(conn.topic, []).append((t, ts.deserialize_ros1(raw, conn.msgtype)))
    return out


def test_robotlaser_log_to_bag(tmp_path):
    log = _shared_head(tmp_path, "freiburg-robot-mapping-course/csail.log", 60)
    outputs, counts = carmen_to_bag.convert(log, str(tmp_path / "c.bag"), quiet=True)
    msgs = _read_bag(outputs[0])
    scans = msgs["/robot_0/base_scan"]
    assert len(scans) == counts["laser"] > 0
    s = scans[0][1]
    assert s.header.frame_id == "robot_0/base_laser_link" and len(s.ranges) == 361
    # CARMEN's no-return readings (the log's maximum) stay beyond range_max: invalid per REP 117
    assert (s.ranges > s.range_max).any() and (s.ranges <= s.range_max).sum() > 100
    stamps = [t for t, _ in msgs["/tf"]]
    assert stamps == sorted(stamps)
    assert msgs["/tf_static"][0][1].transforms[0].child_frame_id == "robot_0/base_laser_link"


def test_split_gives_own_origins_shared_start_and_consistent_truth(tmp_path):
    log = _shared_head(tmp_path, "freiburg-corrected-logs/aces-corrected.log.gz", 3000)
    outputs, _ = carmen_to_bag.convert(log, str(tmp_path / "a.bag"), split=2, quiet=True)
    assert [os.path.basename(o) for o in outputs] == ["a_robot_0.bag", "a_robot_1.bag"]
    truth = yaml.safe_load(open(tmp_path / "a.truth.yaml"))
    ab, ba = truth["pairs"]["robot_0->robot_1"], truth["pairs"]["robot_1->robot_0"]
    comp = compose(ab, ba)
    assert comp == pytest.approx((0, 0, 0), abs=1e-9)
    starts = []
    for k, o in enumerate(outputs):
        msgs = _read_bag(o)
        first = msgs["/robot_%d/odom" % k][0][1]
        assert abs(first.pose.pose.position.x) < 1e-9 and abs(first.pose.pose.position.y) < 1e-9
        starts.append(msgs["/robot_%d/odom" % k][0][0])
    assert abs(starts[0] - starts[1]) < 0.2e9


def test_missing_log_is_a_clear_error(tmp_path, capsys):
    assert carmen_to_bag.main([str(tmp_path / "nope.log"), str(tmp_path / "x.bag")]) == 2
    assert "no such log" in capsys.readouterr().err


def _flaser(ranges, pose, t):
    p = " ".join("%.6f" % v for v in pose)
    return "FLASER %d %s %s %s %.6f host %.6f\n" % (len(ranges), " ".join("%.2f" % r for r in ranges), p, p, t, t)


def _raw_and_corrected(tmp_path, n=40, every=3):
    """A raw log (drifting odometry) and a 'corrected' log with every `every`-th scan, true poses, other times."""
    rng = np.random.default_rng(0)
    raw, cor, truth = [], [], []
    for i in range(n):
        true = (0.3 * i, 0.1 * i, 0.02 * i)
        odom = (true[0] * 1.05, true[1] - 0.01 * i, true[2] + 0.004 * i)   # drifts away from the truth
        ranges = rng.uniform(0.5, 8.0, 181)
        raw.append(_flaser(ranges, odom, 1000.0 + 0.2 * i))
        truth.append(true)
        if i % every == 1 % every:
            cor.append(_flaser(ranges, true, 5.0 + 0.2 * i))
    (tmp_path / "raw.log").write_text("".join(raw))
    (tmp_path / "cor.log").write_text("# corrected\n" + "".join(cor))
    return truth


def test_match_scans_pairs_reference_scans_by_ranges(tmp_path):
    _raw_and_corrected(tmp_path)
    raw, _ = carmen.read_log(str(tmp_path / "raw.log"))
    cor, _ = carmen.read_log(str(tmp_path / "cor.log"))
    m = carmen.match_scans(raw, cor)
    assert sorted(m) == list(range(1, 40, 3))
    assert all(m[i].stamp == pytest.approx(5.0 + 0.2 * i) for i in m)


def test_split_truth_from_corrected_log(tmp_path):
    true = _raw_and_corrected(tmp_path)
    outputs, _ = carmen_to_bag.convert(str(tmp_path / "raw.log"), str(tmp_path / "t.bag"), split=2, quiet=True,
                                       truth_log=str(tmp_path / "cor.log"))
    tr = yaml.safe_load(open(tmp_path / "t.truth.yaml"))
    s0, s1 = tr["segments"]["robot_0"]["first_scan"], tr["segments"]["robot_1"]["first_scan"]
    # cuts moved to scans the corrected log has (1, 4, ... ): the first at/after 0, the middle nearest 20
    assert (s0, s1) == (1, 19)
    assert "SLAM-corrected" in tr["pose_source"]
    expect = carmen_to_bag._between(true[s0], true[s1])
    assert tr["pairs"]["robot_0->robot_1"] == pytest.approx(expect, abs=1e-6)
    # the raw odometry would have given another answer: the truth file really uses the corrected poses
    raw, _ = carmen.read_log(str(tmp_path / "raw.log"))
    odo = carmen_to_bag._between(raw[s0].odom, raw[s1].odom)
    assert abs(odo[0] - expect[0]) + abs(odo[2] - expect[2]) > 0.05
    assert tr["segments"]["robot_1"]["scans"] == 40 - s1
    msgs = _read_bag(outputs[1])
    assert msgs["/robot_1/odom"][0][0] == msgs["/robot_1/base_scan"][0][0] == int(round(1000.0 + 0.2 * s0, 6) * 1e9)


def test_slice_and_relations_check(tmp_path):
    true = _raw_and_corrected(tmp_path, every=1)
    # relations between raw timestamps, from the true poses: the truth must score ~0 on them
    rel = tmp_path / "r.relations"
    rel.write_text("".join("%.6f %.6f %.6f %.6f 0 0 0 %.6f\n" % ((1000.0 + 0.2 * i, 1000.0 + 0.2 * (i + 2))
                                                                  + carmen_to_bag._between(true[i], true[i + 2]))
                           for i in range(0, 37)))
    outputs, _ = carmen_to_bag.convert(str(tmp_path / "raw.log"), str(tmp_path / "s.bag"), split=2, quiet=True,
                                       first_scan=10, scans=20, truth_log=str(tmp_path / "cor.log"),
                                       relations_path=str(rel))
    tr = yaml.safe_load(open(tmp_path / "s.truth.yaml"))
    assert tr["scans"] == [10, 30]
    assert tr["segments"]["robot_0"]["scans"] + tr["segments"]["robot_1"]["scans"] == 20
    assert tr["truth_check"]["n"] == 37 and tr["truth_check"]["trans_max_m"] < 1e-4


def test_bad_input_is_one_clear_error(tmp_path, capsys):
    _raw_and_corrected(tmp_path)
    raw, out = str(tmp_path / "raw.log"), str(tmp_path / "x.bag")
    assert carmen_to_bag.main([raw, out, "--split", "2", "--truth", str(tmp_path / "none.log"), "--quiet"]) == 2
    assert "no such truth log" in capsys.readouterr().err
    other = tmp_path / "other.log"
    other.write_text(_flaser([1.0] * 181, (0, 0, 0), 1.0))
    assert carmen_to_bag.main([raw, out, "--split", "2", "--truth", str(other), "--quiet"]) == 2
    assert "shares no scan" in capsys.readouterr().err
    assert carmen_to_bag.main([raw, out, "--first-scan", "500", "--quiet"]) == 2
    assert "the log has 40 scans" in capsys.readouterr().err
    empty = tmp_path / "empty.log"
    empty.write_text("PARAM a 1\nODOM 1 2 x\n")
    assert carmen_to_bag.main([str(empty), out, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "no FLASER or ROBOTLASER1" in err and "line 2: malformed ODOM" in err
    bad = tmp_path / "bad.log.gz"
    bad.write_bytes(b"\x1f\x8b\x08\x00garbage")
    assert carmen_to_bag.main([str(bad), out, "--quiet"]) == 2
    assert "carmen_to_bag:" in capsys.readouterr().err


def test_progress_bar_reaches_100_percent(tmp_path, capsys):
    _raw_and_corrected(tmp_path)
    assert carmen_to_bag.main([str(tmp_path / "raw.log"), str(tmp_path / "p.bag")]) == 0
    err = capsys.readouterr().err
    assert "100% 40/40" in err


def test_true_poses_and_tf_gap(tmp_path):
    true = _raw_and_corrected(tmp_path)
    outputs, _ = carmen_to_bag.convert(str(tmp_path / "raw.log"), str(tmp_path / "g.bag"), quiet=True,
                                       truth_log=str(tmp_path / "cor.log"), tf_gap=(2.0, 1.5))
    tr = yaml.safe_load(open(tmp_path / "g.truth.yaml"))
    seg = tr["segments"]["robot_0"]
    # one robot: odom is the log's, the first scan with a true pose is scan 1; poses relative to the
    # robot's odom frame, whose pose in the world follows from the raw odometry at that scan
    raw, _ = carmen.read_log(str(tmp_path / "raw.log"))
    odom_world = compose(true[1], carmen_to_bag._inverse(raw[1].odom))
    for t, x, y, th in seg["true_poses"]:
        i = int(round((t - 1000.0) / 0.2))
        assert (x, y, th) == pytest.approx(carmen_to_bag._between(odom_world, true[i]), abs=1e-6)
    assert len(seg["true_poses"]) == 13
    gap = seg["tf_gap"]
    assert gap["to"] - gap["from"] == pytest.approx(1.5)
    msgs = _read_bag(outputs[0])
    odom_t = [t / 1e9 for t, _ in msgs["/robot_0/odom"]]
    tf_t = [t / 1e9 for t, _ in msgs["/tf"]]
    assert len(msgs["/robot_0/base_scan"]) == 39         # every scan from scan 1 on, gap or not
    assert not [t for t in odom_t + tf_t if gap["from"] <= t < gap["to"]]
    assert len(odom_t) == 39 - gap["odometry_messages_dropped"] == 39 - 8


def test_segments_make_one_robot_per_piece(tmp_path):
    true = _raw_and_corrected(tmp_path)
    outputs, _ = carmen_to_bag.convert(str(tmp_path / "raw.log"), str(tmp_path / "s.bag"), quiet=True,
                                       segments=[(2, 10), (25, 10)], truth_log=str(tmp_path / "cor.log"))
    tr = yaml.safe_load(open(tmp_path / "s.truth.yaml"))
    seg = tr["segments"]
    # each piece starts at its first scan with a true pose (4 and 25) and keeps its end
    assert (seg["robot_0"]["first_scan"], seg["robot_0"]["scans"]) == (4, 8)
    assert (seg["robot_1"]["first_scan"], seg["robot_1"]["scans"]) == (25, 10)
    assert tr["pairs"]["robot_0->robot_1"] == pytest.approx(carmen_to_bag._between(true[4], true[25]), abs=1e-6)
    # both start together, at the first piece's start time
    assert seg["robot_0"]["bag_time"][0] == seg["robot_1"]["bag_time"][0] == pytest.approx(1000.0 + 0.2 * 4)
    assert len(_read_bag(outputs[1])["/robot_1/base_scan"]) == 10


def test_segments_option_errors(tmp_path, capsys):
    _raw_and_corrected(tmp_path)
    raw, out = str(tmp_path / "raw.log"), str(tmp_path / "x.bag")
    with pytest.raises(SystemExit):
        carmen_to_bag.main([raw, out, "--segments", "3:x"])
    with pytest.raises(SystemExit):
        carmen_to_bag.main([raw, out, "--segments", "0:5,10:5", "--split", "2"])
    assert carmen_to_bag.main([raw, out, "--segments", "0:5,100:5", "--quiet"]) == 2
    assert "segment 100:5: the log has 40 scans" in capsys.readouterr().err


def test_out_of_order_stamps_are_repaired_in_file_order(tmp_path):
    # odometry moves steadily in file order; two stamps are printed 0.8 s early (as in the Intel log)
    lines, stamps = [], [10.0 + 0.1 * i for i in range(100)]
    stamps[7] -= 0.8
    stamps[40] -= 0.8
    for i, t in enumerate(stamps):
        lines.append("ODOM %.3f 0 0 0 0 0 %.3f host %.3f\n" % (0.1 * i, t, t) if i % 2 else
                     _flaser([1.0 + 0.01 * i] * 181, (0.1 * i, 0.0, 0.0), t))
    log = tmp_path / "ooo.log"
    log.write_text("".join(lines))
    recs, _ = carmen.read_log(str(log))
    out, times, synthetic, repaired = carmen_to_bag._usable_times(recs)
    assert not synthetic and repaired == 2
    assert [r.odom[0] for r in out] == pytest.approx([0.1 * i for i in range(100)])  # file order kept
    assert times == pytest.approx([10.0 + 0.1 * i for i in range(100)])              # interpolated
    outputs, _ = carmen_to_bag.convert(str(log), str(tmp_path / "o.bag"), quiet=True)
    xs = [m.pose.pose.position.x for _, m in _read_bag(outputs[0])["/robot_0/odom"]]
    assert xs == sorted(xs)                                                          # never jumps back


def test_summary_line_tells_lines_read_from_scans_written(tmp_path, capsys):
    _raw_and_corrected(tmp_path)
    raw = str(tmp_path / "raw.log")
    assert carmen_to_bag.main([raw, str(tmp_path / "s.bag"), "--first-scan", "5", "--scans", "12", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "read 40 laser" in out and "wrote 12 scans -> " in out, out
    assert carmen_to_bag.main([raw, str(tmp_path / "t.bag"), "--split", "2", "--scans", "20", "--quiet"]) == 0
    assert "wrote 20 scans -> " in capsys.readouterr().out


def _names_in_bag(path):
    """(topics, frames of every header and tf, tf parent -> child pairs) of one bag."""
    msgs = _read_bag(path)
    frames, tfs = set(), set()
    for topic, items in msgs.items():
        for _, m in items:
            if topic in ("/tf", "/tf_static"):
                for tr in m.transforms:
                    tfs.add((tr.header.frame_id, tr.child_frame_id))
            else:
                frames.add(m.header.frame_id)
                if getattr(m, "child_frame_id", None):
                    frames.add(m.child_frame_id)
    return set(msgs), frames, tfs


@pytest.mark.parametrize("how", [["--split", "2"], ["--segments", "2:10,25:10"]])
def test_prefix_names_the_robots_of_a_split(tmp_path, how):
    _raw_and_corrected(tmp_path)
    raw, out = str(tmp_path / "raw.log"), str(tmp_path / "p.bag")
    assert carmen_to_bag.main([raw, out, "--quiet", "--truth", str(tmp_path / "cor.log"),
                               "--prefix", "alpha,bravo"] + how) == 0
    assert sorted(os.listdir(tmp_path)) == ["cor.log", "p.truth.yaml", "p_alpha.bag", "p_bravo.bag", "raw.log"]
    for name in ("alpha", "bravo"):
        topics, frames, tfs = _names_in_bag(str(tmp_path / ("p_%s.bag" % name)))
        assert topics == {"/%s/base_scan" % name, "/%s/odom" % name, "/tf", "/tf_static"}
        assert frames == {"%s/base_laser_link" % name, "%s/odom" % name, "%s/base_link" % name}
        assert tfs == {("%s/odom" % name, "%s/base_link" % name),
                       ("%s/base_link" % name, "%s/base_laser_link" % name)}
    tr = yaml.safe_load(open(tmp_path / "p.truth.yaml"))
    assert set(tr["pairs"]) == {"alpha->bravo", "bravo->alpha"}
    assert list(tr["segments"]) == ["alpha", "bravo"]
    assert tr["segments"]["bravo"]["bag"] == "p_bravo.bag"


def test_prefix_without_split_and_default_names_unchanged(tmp_path):
    _raw_and_corrected(tmp_path)
    raw = str(tmp_path / "raw.log")
    assert carmen_to_bag.main([raw, str(tmp_path / "one.bag"), "--quiet", "--prefix", "alpha"]) == 0
    assert _names_in_bag(str(tmp_path / "one.bag"))[0] == {"/alpha/base_scan", "/alpha/odom", "/tf", "/tf_static"}
    # no --prefix: robot_0 alone, robot_0, robot_1, ... with a split (launch files and tests rely on them)
    assert carmen_to_bag.robot_names(None, 1) == ["robot_0"]
    assert carmen_to_bag.robot_names(None, 3) == ["robot_0", "robot_1", "robot_2"]
    for empty in ("", "  ", []):       # an explicit empty --prefix is no name, not the default
        with pytest.raises(carmen_to_bag.ConvertError, match="no name given"):
            carmen_to_bag.robot_names(empty, 2)
    assert carmen_to_bag.main([raw, str(tmp_path / "d.bag"), "--quiet", "--split", "3"]) == 0
    assert sorted(f for f in os.listdir(tmp_path) if f.startswith("d")) == [
        "d.truth.yaml", "d_robot_0.bag", "d_robot_1.bag", "d_robot_2.bag"]


@pytest.mark.parametrize("args, message", [
    (["--split", "2", "--prefix", "alpha"],
     "--prefix: 1 name (alpha) but --split 2 makes 2 robots: give 2 comma-separated names, one per piece "
     "(e.g. --prefix alpha_0,alpha_1)"),
    (["--segments", "0:5,10:5", "--prefix", "alpha"], "but --segments 0:5,10:5 makes 2 robots: give 2"),
    (["--split", "3", "--prefix", "alpha,bravo"], "2 names (alpha,bravo) but --split 3 makes 3 robots"),
    (["--prefix", "alpha,bravo"], "2 names (alpha,bravo) for 1 robot"),
    (["--split", "2", "--prefix", "alpha,9lives"], "'9lives' is not a ROS name like robot_0"),
    (["--split", "2", "--prefix", "alpha,"], "'' is not a ROS name"),
    (["--split", "2", "--prefix", "alpha,alpha"], "alpha given more than once"),
])
def test_bad_prefix_is_one_line_and_exit_2_before_reading(tmp_path, capsys, args, message):
    _raw_and_corrected(tmp_path)
    out = str(tmp_path / "x.bag")
    assert carmen_to_bag.main([str(tmp_path / "raw.log"), out, "--quiet"] + args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("carmen_to_bag: --prefix") and message in err, err
    assert not [f for f in os.listdir(tmp_path) if f.startswith("x")]
    with pytest.raises(carmen_to_bag.ConvertError, match="--prefix"):      # the library call checks too
        carmen_to_bag.convert(str(tmp_path / "raw.log"), out, prefix="alpha", split=2, quiet=True)


def test_help_tells_how_to_name_the_robots_of_a_split(capsys):
    with pytest.raises(SystemExit) as e:
        carmen_to_bag.main(["--help"])
    assert e.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "--prefix NAME[,NAME,...]" in text and "--split 2 --prefix alpha,bravo" in text
    assert "a single name with --split N > 1 is an error (give N names)" in text
