"""Map scores against a known world (mrslam.metrics)."""
import math

import numpy as np
import pytest

from mrslam import geometry, metrics
from mrslam.mapio import Grid


def _world():
    d = np.zeros((100, 120), np.int8)
    d[0, :] = d[-1, :] = 100
    d[:, 0] = d[:, -1] = 100
    d[40:60, 60] = 100
    return Grid(d, 0.05, (-1.0, -2.0, 0.0))


def _as_robot_map(world, start):
    """The world seen from a robot map frame at `start` (exactly resampled, as SLAM would)."""
    return metrics.resample_to(world, geometry.inverse(start),
                               Grid(np.zeros((160, 160), np.int8), 0.05, (-4.0, -4.0, 0.0)))


def test_identity_scores_perfect():
    w = _world()
    s = metrics.map_scores(w, w, (0, 0, 0))
    assert s["coverage"] == 1.0 and s["occ_precision"] == 1.0 and s["occ_recall"] == 1.0
    assert s["free_iou"] == 1.0 and s["footprint_cells"] == 0


def test_map_in_a_rotated_robot_frame_scores_high():
    w = _world()
    start = (1.5, 0.5, math.radians(90))
    m = _as_robot_map(w, start)
    s = metrics.map_scores(w, m, start)
    assert s["occ_precision"] > 0.95 and s["occ_recall"] > 0.95 and s["coverage"] > 0.95


def test_wrong_pose_lowers_precision_and_recall():
    w = _world()
    s = metrics.map_scores(w, w, (0.25, 0.0, 0.0))   # 5 cells off
    assert s["occ_precision"] < 0.7 and s["occ_recall"] < 0.7


def test_unknown_map_has_no_coverage():
    w = _world()
    m = Grid(np.full(w.data.shape, -1, np.int8), w.resolution, w.origin)
    s = metrics.map_scores(w, m, (0, 0, 0))
    assert s["coverage"] == 0.0 and s["occ_precision"] == 0.0


def test_teammate_footprint_is_found():
    w = _world()
    m = w.copy()
    c, r = m.world_to_cell(0.5, 0.5)
    m.data[int(r) - 3:int(r) + 3, int(c) - 3:int(c) + 3] = 100
    paths = [(0.2, [(0.5, 0.5), (0.6, 0.5)])]
    assert metrics.map_scores(w, m, (0, 0, 0), teammate_paths=paths)["footprint_cells"] >= 20
    assert metrics.map_scores(w, w, (0, 0, 0), teammate_paths=paths)["footprint_cells"] == 0


def test_observed_masks_from_scans():
    w = _world()
    ang = np.linspace(-math.pi, math.pi, 720, endpoint=False)
    # from (0.5, 0.5): walls of the box at known distances; use a range cap of 1 m
    rng = np.full(ang.shape, np.inf)
    free, wall = metrics.observed_from_scans(w, [(0.5, 0.5, ang, rng, 1.0)])
    assert free.sum() > 0.8 * math.pi * (1.0 / 0.05) ** 2 and wall.sum() == 0


def test_observed_masks_ignore_too_close_and_invalid_readings():
    # REP 117: -inf (closer than range_min) and NaN (invalid) observe nothing; only +inf is a
    # beam that saw free space out to range_max
    w = _world()
    ang = np.linspace(-math.pi, math.pi, 720, endpoint=False)
    for bad in (-np.inf, np.nan):
        free, wall = metrics.observed_from_scans(w, [(0.5, 0.5, ang, np.full(ang.shape, bad), 1.0)])
        assert free.sum() <= 4 and wall.sum() == 0
    half = np.where(np.cos(ang) > 0, np.inf, -np.inf)   # east half no return, west half too close
    free, _ = metrics.observed_from_scans(w, [(0.5, 0.5, ang, half, 1.0)])
    full, _ = metrics.observed_from_scans(w, [(0.5, 0.5, ang, np.full(ang.shape, np.inf), 1.0)])
    assert 0.4 * full.sum() < free.sum() < 0.6 * full.sum()


def test_transform_error():
    t, r = metrics.transform_error((1.0, 0.1, math.radians(2)), (1.0, 0.0, 0.0))
    assert t == pytest.approx(0.1, abs=1e-6) and r == pytest.approx(2.0)


def test_tolerance_is_in_cells_of_the_coarser_map():
    w = _world()                       # 0.05 m
    coarse = metrics.resample_to(w, (0, 0, 0), Grid(np.zeros((50, 60), np.int8), 0.1, w.origin))
    # shifted by 0.08 m: beyond one world cell, within one coarse cell
    s = metrics.map_scores(w, coarse, (0.08, 0.0, 0.0))
    assert s["occ_precision"] > 0.9


def test_geometry_compose_inverse_between():
    a, b = (1.0, 2.0, 0.5), (-0.3, 0.7, -2.0)
    assert geometry.compose(a, geometry.inverse(a)) == pytest.approx((0, 0, 0), abs=1e-12)
    assert geometry.compose(a, geometry.between(a, b)) == pytest.approx(b)
    assert geometry.compose((0, 0, math.pi / 2), (1, 0, 0)) == pytest.approx((0, 1, math.pi / 2))


def test_perfect_coarse_map_of_a_fine_world_scores_full():
    """A perfect 0.05 m map of a 0.02 m world (walls fill the cells they touch): no resolution penalty."""
    d = np.zeros((250, 250), np.int8)          # 5 x 5 m at 0.02 m
    d[:5, :] = d[-5:, :] = 100
    d[:, :5] = d[:, -5:] = 100
    d[100:140, 120:126] = 100                  # a box whose sides are off the 0.05 m lattice
    w = Grid(d, 0.02, (0.0, 0.0, 0.0))
    coarse = np.zeros((100, 100), np.int8)
    for r in range(100):
        for c in range(100):
            cell = d[int(r * 2.5):int(math.ceil((r + 1) * 2.5)), int(c * 2.5):int(math.ceil((c + 1) * 2.5))]
            coarse[r, c] = 100 if (cell >= 65).any() else 0
    m = Grid(coarse, 0.05, (0.0, 0.0, 0.0))
    s = metrics.map_scores(w, m, (0, 0, 0))
    assert s["coverage"] == pytest.approx(1.0, abs=0.005)
    assert s["occ_precision"] == 1.0 and s["occ_recall"] == 1.0
    half = Grid(np.where(np.arange(100)[None, :] < 50, coarse, -1).astype(np.int8), 0.05, (0.0, 0.0, 0.0))
    assert metrics.map_scores(w, half, (0, 0, 0))["coverage"] == pytest.approx(0.5, abs=0.03)
