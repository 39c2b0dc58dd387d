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


def _slice(src, dst, n_lines):
    opener = gzip.open if src.endswith(".gz") else open
    with opener(src, "rt") as f, open(dst, "w") as g:
        for i, line in enumerate(f):
            if i >= n_lines:
                break
            g.write(line)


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
    src = os.path.join(SHARED, "freiburg-robot-mapping-course", "csail.log")
    if not os.path.exists(src):
        pytest.skip("shared data not present")
    log = tmp_path / "csail_head.log"
    _slice(src, str(log), 60)
    outputs, counts = carmen_to_bag.convert(str(log), str(tmp_path / "c.bag"), quiet=True)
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
    src = os.path.join(SHARED, "freiburg-corrected-logs", "aces-corrected.log.gz")
    if not os.path.exists(src):
        pytest.skip("shared data not present")
    log = tmp_path / "aces_head.log"
    _slice(src, str(log), 3000)
    outputs, _ = carmen_to_bag.convert(str(log), str(tmp_path / "a.bag"), split=2, quiet=True)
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
