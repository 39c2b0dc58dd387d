"""The demo's output files (tools/demo.py): PNGs that show what the PGMs hold, team.png, the
printed table's legend. The mission itself is checked by the e2e rostests."""
import importlib.util
import os
import sys
import types

import matplotlib.image
import numpy as np

from mrslam import mapio

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _demo():
    """tools/demo.py as a module, without leaving its sys.path entries (tools/, src/) behind for
    the other tests of this worker."""
    path = list(sys.path)
    try:
        spec = importlib.util.spec_from_file_location("mrslam_tools_demo", os.path.join(ROOT, "tools", "demo.py"))
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    finally:
        sys.path[:] = path
    return mod


def _grid(value=50):
    data = np.full((40, 60), -1, np.int8)
    data[5:35, 5:55] = 0
    data[5, 5:55] = 100
    data[20:23, 30:33] = value        # neither free nor occupied: unknown in the PGM
    return mapio.Grid(data, 0.05, (-1.5, -1.0, 0.0))


def test_png_shows_the_pgm(tmp_path):
    g = _grid()
    pgm = mapio.save_map(g, str(tmp_path / "m.yaml"))
    _demo().save_png(g, str(tmp_path / "m.png"))
    png = matplotlib.image.imread(str(tmp_path / "m.png"))
    grey = np.rint(png[..., 0] * 255).astype(np.uint8)
    raw = open(pgm, "rb").read()
    pix = np.frombuffer(raw[-g.width * g.height:], np.uint8).reshape(g.height, g.width)
    np.testing.assert_array_equal(grey, pix)


def test_team_figure_is_written(tmp_path):
    demo = _demo()
    world = _grid(100)
    robot = types.SimpleNamespace(start=(0.0, 0.0, 0.0))
    worldspec = types.SimpleNamespace(robot=lambda p: robot)
    rec = types.SimpleNamespace(paths={"robot_0": [(0.0, 0.0, 0.0, 0.0), (1.0, 0.5, 0.2, 0.0)],
                                       "robot_1": []})
    path = str(tmp_path / "team.png")
    demo.figure(path, world, worldspec, {"robot_0": _grid(), "robot_1": _grid()}, rec)
    img = matplotlib.image.imread(path)
    assert img.shape[1] > 2 * img.shape[0]          # three panels side by side


def test_summary_explains_its_columns(capsys):
    scores = {"coverage": 0.9, "occ_precision": 1.0, "occ_recall": 0.95, "free_iou": 0.9,
              "footprint_cells": 0}
    out = {"world": "w", "sim_time_s": 10.0, "wall_time_s": 5.0, "real_time_factor_achieved": 2.0,
           "world_resolution": 0.02,
           "robots": {"robot_0": {"map": scores, "global_map": scores, "exchanges": 3,
                                  "bytes_sent": 2048, "scans": {"raw": 10, "filtered": 10},
                                  "slam_pose_error": None,
                                  "transforms": {"robot_1": {"accepted": [1.0, 2.0, 0.1],
                                                             "error_m": 0.001, "error_deg": 0.01,
                                                             "via": None}}}}}
    _demo().print_summary(out, "/tmp/x")
    text = capsys.readouterr().out
    rows = [l for l in text.splitlines() if l.startswith("robot_0 ")]
    assert "3/2" in rows[0] and "3/2" not in rows[1]    # exchanges once per robot, on its map row
    assert "feet: occupied cells (of the world's 0.02 m grid)" in text
    assert "slam_poses.json" in text
