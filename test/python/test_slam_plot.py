"""Tests of mrslam.slam_plot (the figure of a slam_offline run) and relations.matched_relations."""

import json
import math

import numpy as np
import pytest

from mrslam import mapio, relations, slam_plot


def make_run(d, with_episode=True, old_columns=False):
    """A slam_offline-like output directory: a 4 m square room, a circle of poses, 40 updates."""
    data = np.full((100, 120), mapio.FREE, dtype=np.int8)
    data[:, :2] = data[:, -2:] = data[:2, :] = data[-2:, :] = mapio.OCCUPIED
    data[40:60, 90:] = mapio.UNKNOWN
    mapio.save_map(mapio.Grid(data, 0.05, (-3.0, -2.5, 0.0)), str(d / "map.yaml"))
    with open(d / "trajectory.txt", "w") as f:
        for i in range(200):
            a = 2 * math.pi * i / 200
            f.write("%.6f %.6f %.6f %.6f\n" % (i * 0.1, 1.5 * math.cos(a), 1.5 * math.sin(a), a + math.pi / 2))
    cols = ["scan", "stamp", "neff", "score_ratio", "supported_hits", "conflicting_hits", "conflict_ratio",
            "crossing_beams", "beams", "resampled", "wide_search_moved"]
    if old_columns:
        cols = cols[:7] + ["resampled"]
    with open(d / "updates.tsv", "w") as f:
        f.write("\t".join(cols) + "\n")
        for k in range(40):
            row = {"scan": 5 * k, "stamp": 0.5 * k, "neff": 30 - (k % 10), "score_ratio": 0.9, "supported_hits": 150,
                   "conflicting_hits": k % 4, "conflict_ratio": (k % 4) / (150 + k % 4), "crossing_beams": k % 3,
                   "beams": 181, "resampled": int(k % 10 == 9), "wide_search_moved": 30 if k == 20 else 0}
            f.write("\t".join(str(row[c]) for c in cols) + "\n")
    stats = {"particles": 30, "lost_track": with_episode,
             "lost_track_intervals": [{"start_scan": 100, "end_scan": None}] if with_episode else [],
             "map_conflict_intervals": [{"start_scan": 40, "end_scan": 55}] if with_episode else []}
    (d / "stats.json").write_text(json.dumps(stats))
    rel = d / "run.relations"
    with open(rel, "w") as f:
        for i in range(0, 190, 10):
            t1, t2 = i * 0.1, (i + 10) * 0.1
            # the true motion between the two poses of the circle, except one relation 0.5 m off
            p1 = (1.5 * math.cos(2 * math.pi * i / 200), 1.5 * math.sin(2 * math.pi * i / 200),
                  2 * math.pi * i / 200 + math.pi / 2)
            p2 = (1.5 * math.cos(2 * math.pi * (i + 10) / 200), 1.5 * math.sin(2 * math.pi * (i + 10) / 200),
                  2 * math.pi * (i + 10) / 200 + math.pi / 2)
            r = relations.relative(p1, p2)
            dx = 0.5 if i == 50 else 0.0
            f.write("%.6f %.6f %.6f %.6f 0 0 0 %.6f\n" % (t1, t2, r[0] + dx, r[1], r[2]))
    return rel


def test_plot_writes_a_picture_with_the_bad_relations(tmp_path):
    rel = make_run(tmp_path)
    png = slam_plot.plot_run(str(tmp_path), relations_path=str(rel))
    assert png == str(tmp_path / "run.png")
    import matplotlib.image
    img = matplotlib.image.imread(png)
    assert img.shape[0] > 500 and img.shape[1] > 1000
    # not a blank canvas: the map, the path and the panels put many shades on it
    assert len(np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 50


def test_plot_reads_files_of_an_older_version(tmp_path):
    make_run(tmp_path, with_episode=False, old_columns=True)
    assert slam_plot.main([str(tmp_path), "--png", str(tmp_path / "x.png")]) == 0
    assert (tmp_path / "x.png").stat().st_size > 10000


def test_matched_relations_pairs_poses_with_errors(tmp_path):
    rel = make_run(tmp_path)
    traj = relations.load_trajectory(str(tmp_path / "trajectory.txt"))
    rows, skipped = relations.matched_relations(traj, relations.load_relations(str(rel)))
    assert skipped == 0 and len(rows) == 19
    bad = [r for r in rows if r[2] > 0.2]
    assert len(bad) == 1
    assert bad[0][2] == pytest.approx(0.5, abs=1e-5)
    assert bad[0][0] == pytest.approx((1.5 * math.cos(math.pi / 2), 1.5 * math.sin(math.pi / 2), math.pi), abs=1e-5)
    # relation_errors is the same figures without the poses
    errs, _ = relations.relation_errors(traj, relations.load_relations(str(rel)))
    assert [e[0] for e in errs] == [r[2] for r in rows]


def test_missing_run_is_a_clear_error(tmp_path, capsys):
    assert slam_plot.main([str(tmp_path / "nothing")]) == 2
    assert "plot_slam_run:" in capsys.readouterr().err


def test_benches_get_a_warning_not_an_exception(tmp_path, capsys):
    assert slam_plot.plot_run_or_warn(str(tmp_path / "nothing"), prog="bench/x") is None
    assert "bench/x: no figure for" in capsys.readouterr().err
    make_run(tmp_path)
    assert slam_plot.plot_run_or_warn(str(tmp_path)) == str(tmp_path / "run.png")


def _legend_texts(fig):
    return [t.get_text() for a in fig.axes if a.get_legend() for t in a.get_legend().get_texts()]


def _close(fig):
    import matplotlib.pyplot as plt
    plt.close(fig)


def test_title_names_the_log_of_stats_json(tmp_path):
    run = tmp_path / "slam"
    run.mkdir()
    make_run(run)
    stats = json.loads((run / "stats.json").read_text())
    stats["log"] = "/data/logs/intel.clf"
    (run / "stats.json").write_text(json.dumps(stats))
    fig = slam_plot.build_figure(str(run))
    try:
        lines = fig.axes[0].get_title().split("\n")
        assert lines[0] == "intel.clf"
        assert "slam" not in lines[0]
        assert "LOST TRACK (1 episode)" in lines[1] and "map conflicts: 1" in lines[1]
    finally:
        _close(fig)


def test_title_falls_back_to_the_folder(tmp_path):
    run = tmp_path / "myrun"
    run.mkdir()
    make_run(run, with_episode=False)  # its stats.json has no log
    fig = slam_plot.build_figure(str(run) + "/")
    try:
        assert fig.axes[0].get_title() == "myrun"
    finally:
        _close(fig)
    (run / "stats.json").unlink()
    assert slam_plot.run_title(str(run), {}) == "myrun"
    assert slam_plot.run_title(str(run), {"log": ""}) == "myrun"
    assert slam_plot.run_title(str(run), {"log": "rel/dir/aces.log.gz"}) == "aces.log.gz"


def test_path_colour_has_a_labelled_colour_bar_of_scan_index(tmp_path):
    from matplotlib.collections import LineCollection
    make_run(tmp_path)
    fig = slam_plot.build_figure(str(tmp_path))
    try:
        ax = fig.axes[0]
        assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
        assert ax.get_aspect() == 1.0
        paths = [c for c in ax.collections if isinstance(c, LineCollection) and c.get_array() is not None]
        assert len(paths) == 1
        lc = paths[0]
        assert lc.colorbar is not None
        assert "scan index" in lc.colorbar.ax.get_ylabel()
        # 200 poses, one per scan: segment k coloured by scan k, the scale spanning scans 0..199
        assert list(lc.get_array()) == list(range(199))
        assert lc.get_clim() == (0, 199)
    finally:
        _close(fig)


def test_path_is_drawn_in_the_files_scan_order(tmp_path):
    make_run(tmp_path)
    lines = (tmp_path / "trajectory.txt").read_text().splitlines()
    # a stamp jittering backwards (as Intel's): the path keeps the file's order
    t, rest = lines[50].split(" ", 1)
    lines[50] = "%.6f %s" % (float(t) - 0.35, rest)
    (tmp_path / "trajectory.txt").write_text("\n".join(lines) + "\n")
    fig = slam_plot.build_figure(str(tmp_path))
    try:
        lc = [c for c in fig.axes[0].collections if c.get_array() is not None][0]
        seg = lc.get_segments()
        x50, y50 = (float(v) for v in lines[50].split()[1:3])
        assert seg[50][0] == pytest.approx([x50, y50])
        assert seg[49][1] == pytest.approx([x50, y50])
    finally:
        _close(fig)


def test_shaded_spans_are_in_a_legend(tmp_path):
    make_run(tmp_path)
    fig = slam_plot.build_figure(str(tmp_path))
    try:
        texts = _legend_texts(fig)
        assert texts.count(slam_plot.LOST_TRACK_LABEL) == 1
        assert texts.count(slam_plot.MAP_CONFLICT_LABEL) == 1
        # the map-conflict entry is on the panel with the orange span (the last one)
        last = fig.axes[-1] if fig.axes[-1].get_legend() else None
        assert last is not None
        assert slam_plot.MAP_CONFLICT_LABEL in [t.get_text() for t in last.get_legend().get_texts()]
    finally:
        _close(fig)
    make_run(tmp_path, with_episode=False)
    fig = slam_plot.build_figure(str(tmp_path))
    try:
        texts = _legend_texts(fig)
        assert slam_plot.LOST_TRACK_LABEL not in texts and slam_plot.MAP_CONFLICT_LABEL not in texts
    finally:
        _close(fig)
