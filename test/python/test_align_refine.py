"""The aligner's refinements: the polish of a placement on its score (and the
point look-up score it runs on), and the second chance of further hypotheses
when the first pass is rejected."""

import math

import numpy as np
import pytest

from mrslam import align as malign
from mrslam.align import AlignParams, align, pose_to_matrix
from test_align_fixtures import make_building, make_disjoint_pair, make_pair, overlap_error


@pytest.fixture(scope="module")
def buildings():
    return [make_building(s) for s in (201, 202, 203)]


def _grid_transform(ga, gb, pose):
    """(r, t) in grid metres of the pose of B's map frame in A's map frame."""
    m = np.linalg.inv(pose_to_matrix(*ga.origin)) @ pose_to_matrix(*pose) @ pose_to_matrix(*gb.origin)
    return m[:2, :2], m[:2, 2]


def _pair_at_truth(building, seed, overlap):
    """A pair cut from ``building``, its true pose, its working state and the true
    placement in grid metres."""
    ga, gb, true, _ = make_pair(building, np.random.default_rng(seed), overlap)
    c = malign._Pair(ga, gb, AlignParams())
    r, t = _grid_transform(ga, gb, true)
    return ga, gb, true, c, r, t


def _map_pose(ga, gb, r, t):
    g = np.eye(3)
    g[:2, :2], g[:2, 2] = r, t
    return malign.matrix_to_pose(pose_to_matrix(*ga.origin) @ g @ np.linalg.inv(pose_to_matrix(*gb.origin)))


def _turned(r, t, piv, dth, dxy):
    c, s = math.cos(dth), math.sin(dth)
    rr = np.array([[c, -s], [s, c]])
    return rr @ r, rr @ (t - piv) + piv + np.asarray(dxy, float)


def test_quick_score_tracks_the_full_score(buildings):
    ga, gb, true, c, r, t = _pair_at_truth(buildings[0], 4, 0.6)
    quick = c.quick_scorer(r, t)
    full = [c.evaluate(r, t + (dx, 0.0), "")[0] for dx in (0.0, 0.05, 0.1, 0.3)]
    fast = [quick(r, t + (dx, 0.0)) for dx in (0.0, 0.05, 0.1, 0.3)]
    assert full[0] > 0
    for f, q in zip(full, fast):
        assert abs(q - f) <= 0.15 * full[0], (full, fast)
    assert fast == sorted(fast, reverse=True)  # farther from the truth: lower


@pytest.mark.parametrize("k", range(3))
def test_polish_pulls_an_offset_placement_back(buildings, k):
    ga, gb, true, c, r, t = _pair_at_truth(buildings[k], 30 + k, 0.6)
    piv = r @ c.wb.occ_pts.mean(0) + t
    # 1.5 cells and 0.4 deg off: within the polish's reach, beyond the success tolerance of 1 cell
    r0, t0 = _turned(r, t, piv, math.radians(0.4), (1.5 * c.res_w, -0.5 * c.res_w))
    start = c.evaluate(r0, t0, "test")
    out = malign._polish(c, start, c.p)
    err0 = overlap_error(gb, _map_pose(ga, gb, r0, t0), true)
    err1 = overlap_error(gb, _map_pose(ga, gb, out[1], out[2]), true)
    assert out[0] >= start[0]
    assert err1 < 0.5 * err0 and err1 < 0.5 * c.res_w, (err0, err1)


def test_polish_keeps_a_placement_already_at_the_best_score(buildings):
    ga, gb, true, c, r, t = _pair_at_truth(buildings[1], 40, 0.7)
    row = c.evaluate(r, t, "test")
    out = malign._polish(c, row, c.p)
    assert out[0] >= row[0]
    assert overlap_error(gb, _map_pose(ga, gb, out[1], out[2]), true) < 0.5 * c.res_w


def test_second_chance_leaves_accepted_results_unchanged(buildings):
    rng = np.random.default_rng(12)
    accepted = 0
    for k in range(3):
        ga, gb, _, _ = make_pair(buildings[k], rng, 0.7)
        with_fb = align(ga, gb)
        without = align(ga, gb, AlignParams(fallback=False))
        assert with_fb.ok == without.ok
        if without.ok:
            accepted += 1
            assert "fallback" not in with_fb.extra
            assert (with_fb.x, with_fb.y, with_fb.theta) == (without.x, without.y, without.theta)
    assert accepted >= 2


def test_second_chance_on_disjoint_maps_is_tried_and_still_rejects(buildings):
    rng = np.random.default_rng(13)
    for k in range(3):
        ga, gb = make_disjoint_pair(buildings[k], rng, size_m=(12.0, 10.0))
        r = align(ga, gb)
        assert not r.ok and r.reason, (k, r)
        assert r.extra.get("fallback") is True


@pytest.mark.parametrize("k", range(3))
def test_fine_refinement_brings_a_placement_on_the_score_plateau_below_the_cell(buildings, k):
    ga, gb, true, c, r, t = _pair_at_truth(buildings[k], 50 + k, 0.6)
    piv = r @ c.wb.occ_pts.mean(0) + t
    # 0.4 cell and 0.3 deg off: inside the wall tolerance (1.5 cells), where the validation's
    # score is flat and the polish may stop
    r0, t0 = _turned(r, t, piv, math.radians(0.3), (0.3 * c.res_w, -0.25 * c.res_w))
    r1, t1 = malign._fine(c, r0, t0, c.evaluate(r0, t0, "")[0], c.p)
    err0 = overlap_error(gb, _map_pose(ga, gb, r0, t0), true)
    err1 = overlap_error(gb, _map_pose(ga, gb, r1, t1), true)
    dth = abs(math.degrees(math.atan2(r1[1, 0], r1[0, 0]) - math.atan2(r[1, 0], r[0, 0])))
    assert err1 < 0.5 * err0, (err0, err1)
    assert dth < 0.15, dth


@pytest.mark.parametrize("off_cells", [2.0, 3.0])
def test_fine_refinement_never_moves_a_placement_beyond_the_wall_tolerance(buildings, off_cells):
    ga, gb, true, c, r, t = _pair_at_truth(buildings[0], 60, 0.6)
    # 2-3 cells off: the fixed wall set (walls near the other map's walls) is then partly
    # wrong; whatever the search does, B's walls move by at most the wall tolerance
    r0, t0 = r, t + np.array([off_cells * c.res_w, 0.0])
    r1, t1 = malign._fine(c, r0, t0, c.evaluate(r0, t0, "")[0], c.p)
    moved = np.sqrt(np.mean(np.sum((c.wb.occ_pts @ r1.T + t1 - (c.wb.occ_pts @ r0.T + t0)) ** 2, 1)))
    assert moved <= c.p.wall_tolerance * c.res_w + 1e-9


def test_accepted_alignment_is_refined_and_rejections_are_untouched(buildings):
    rng = np.random.default_rng(14)
    for k in range(3):
        ga, gb, true, _ = make_pair(buildings[k], rng, 0.6)
        fine = align(ga, gb)
        coarse = align(ga, gb, AlignParams(fine=False))
        assert fine.ok == coarse.ok and fine.reason == coarse.reason
        if fine.ok:
            assert overlap_error(gb, (fine.x, fine.y, fine.theta), true) <= \
                overlap_error(gb, (coarse.x, coarse.y, coarse.theta), true) + 0.25 * 0.05


def _room_with_wall(faces):
    """A 6 x 5 m room at 0.05 m (outer walls, an L-shaped cabinet) with interior walls along
    x = 2, 3 and 4 m whose ``faces`` ("both": 2 cells thick, "west": only the west face) are
    mapped."""
    from mrslam.mapio import Grid
    res, w, h = 0.05, 120, 100
    d = np.zeros((h, w), np.int16)
    d[0, :] = d[-1, :] = 100
    d[:, 0] = d[:, -1] = 100
    d[70:72, 20:40] = 100      # cabinet: the L breaks the room's symmetry
    d[50:72, 20:22] = 100
    for x in (40, 60, 80):
        d[20:80, x] = 100      # interior wall, west face
        if faces == "both":
            d[20:80, x + 1] = 100  # east face
    return Grid(d, res, (0.0, 0.0, 0.0))


def test_fine_refinement_keeps_an_exact_placement_where_one_map_saw_walls_from_one_side_only():
    # A has both faces of the interior walls (mapped from both sides), B only the west ones:
    # the east faces lie a cell from B's walls; the refinement must not slide B onto them
    ga, gb = _room_with_wall("both"), _room_with_wall("west")
    c = malign._Pair(ga, gb, AlignParams())
    r1, t1 = malign._fine(c, np.eye(2), np.zeros(2), c.evaluate(np.eye(2), np.zeros(2), "")[0], c.p)
    assert float(np.hypot(*t1)) < 0.1 * c.res_w, t1
    assert abs(math.atan2(r1[1, 0], r1[0, 0])) < math.radians(0.05)
