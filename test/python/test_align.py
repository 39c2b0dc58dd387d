"""Alignment on synthetic pairs with known transforms and on real map pairs."""

import math
import os

import numpy as np
import pytest

from mrslam.align import AlignParams, align, is_proper_rotation, kabsch_2d, pose_to_matrix
from mrslam.mapio import Grid, load_map
from test_align_fixtures import (make_building, make_disjoint_pair, make_pair, overlap_error,
                                 pose_error, add_noise, view)

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data",
                    "map-merging-mapstitch-data")
DATA = os.path.normpath(os.environ.get("MRSLAM_MAPSTITCH_DATA", DATA))


@pytest.fixture(scope="module")
def buildings():
    return [make_building(s) for s in (101, 102, 103, 104)]


def _accurate(res, gb, true, cell):
    est = (res.x, res.y, res.theta)
    return overlap_error(gb, est, true) <= 2 * cell and pose_error(est, true)[1] <= math.radians(1.0)


def test_kabsch_recovers_rigid_transform():
    rng = np.random.default_rng(0)
    src = rng.uniform(-5, 5, (30, 2))
    th = 0.7
    r = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    dst = src @ r.T + [1.5, -2.0]
    r2, t2 = kabsch_2d(src, dst)
    assert np.allclose(r2, r) and np.allclose(t2, [1.5, -2.0])
    assert is_proper_rotation(r2)


def test_proper_rotation_check_rejects_reflection_scale_nan():
    assert not is_proper_rotation(np.diag([1.0, -1.0]))
    assert not is_proper_rotation(1.1 * np.eye(2))
    assert not is_proper_rotation(np.array([[np.nan, 0], [0, 1]]))
    assert is_proper_rotation(pose_to_matrix(0, 0, 2.0)[:2, :2])


def test_same_map_gives_identity(buildings):
    g, _, _, _ = make_pair(buildings[0], np.random.default_rng(1), 0.5)
    r = align(g, g)
    assert r.ok, r.reason
    assert abs(r.x) < 0.02 and abs(r.y) < 0.02 and abs(r.theta) < 1e-3
    assert r.acceptance > 0.99


@pytest.mark.parametrize("res_a,res_b", [(0.05, 0.05), (0.05, 0.1), (0.04, 0.05), (0.025, 0.05)])
def test_known_transform_high_overlap(buildings, res_a, res_b):
    rng = np.random.default_rng(int(res_a * 1000 + res_b * 100))
    good = 0
    for k in range(3):
        ga, gb, true, _ = make_pair(buildings[k], rng, 0.75, res_a=res_a, res_b=res_b)
        r = align(ga, gb)
        if r.ok:
            assert _accurate(r, gb, true, max(res_a, res_b)), (r, true)
            good += 1
    assert good >= 2


def test_overlap_40_percent_different_origins(buildings):
    """~40 % overlap, random map frames, grid origins with yaw; every accepted
    transform must be right, and most pairs must be found."""
    rng = np.random.default_rng(7)
    good, n = 0, 8
    for k in range(n):
        ga, gb, true, _ = make_pair(buildings[k % 4], rng, 0.4, res_a=0.05, res_b=(0.05, 0.04)[k % 2])
        r = align(ga, gb)
        if r.ok:
            assert _accurate(r, gb, true, 0.05), (k, r, true)
            good += 1
    assert good >= n // 2


def test_noisy_pair_still_aligns_correctly(buildings):
    rng = np.random.default_rng(11)
    for k in range(3):
        ga, gb, true, _ = make_pair(buildings[k], rng, 0.7)
        gb = add_noise(gb, rng, dropout=0.15, salt=0.001, blobs=3)
        r = align(ga, gb)
        if r.ok:
            assert _accurate(r, gb, true, 0.05)


def test_different_buildings_are_rejected(buildings):
    rng = np.random.default_rng(3)
    for k in range(6):
        ga, _, _, _ = make_pair(buildings[k % 4], rng, 0.5)
        gb, _, _, _ = make_pair(buildings[(k + 1) % 4], rng, 0.5)
        r = align(ga, gb)
        assert not r.ok, (k, r)
        assert r.reason


def test_disjoint_crops_of_same_building_are_rejected(buildings):
    rng = np.random.default_rng(5)
    for k in range(8):
        ga, gb = make_disjoint_pair(buildings[k % 4], rng, size_m=(12.0, 10.0))
        r = align(ga, gb)
        assert not r.ok, (k, r)


def test_empty_and_featureless_maps_are_rejected():
    empty = Grid(np.full((100, 100), -1, np.int8), 0.05)
    free = Grid(np.zeros((100, 100), np.int8), 0.05)
    b = make_building(9)
    g, _, _, _ = make_pair(b, np.random.default_rng(0), 0.5)
    for x, y in ((empty, g), (g, empty), (free, free)):
        r = align(x, y)
        assert not r.ok and r.reason
    for shape in ((0, 5), (5, 0), (0, 0)):       # no cells at all: OpenCV's labelling crashed on them
        none = Grid(np.zeros(shape, np.int8), 0.05)
        for x, y, name in ((none, g, "A"), (g, none, "B")):
            r = align(x, y)
            assert not r.ok and r.reason == "map %s has no cells (%d x %d)" % (name, shape[1], shape[0])


def test_sift_detector(buildings):
    rng = np.random.default_rng(21)
    good = 0
    for k in range(2):
        ga, gb, true, _ = make_pair(buildings[k], rng, 0.75)
        r = align(ga, gb, AlignParams(detector="sift"))
        if r.ok:
            assert _accurate(r, gb, true, 0.05)
            good += 1
    assert good >= 1


def test_unknown_detector_raises(buildings):
    g, _, _, _ = make_pair(buildings[0], np.random.default_rng(0), 0.5)
    with pytest.raises(ValueError):
        align(g, g, AlignParams(detector="surf"))


def test_two_544_maps_at_4cm(buildings):
    """The seed's partial maps: 544x544 at 0.04 m. How fast is measured by bench/align_merge
    (--quick), not here."""
    rng = np.random.default_rng(2)
    ga, gb, true, _ = make_pair(buildings[1], rng, 0.6, size_m=(19.0, 19.0), res_a=0.04, res_b=0.04)
    ga = Grid(ga.data[:544, :544], 0.04, ga.origin)
    gb = Grid(gb.data[:544, :544], 0.04, gb.origin)
    r = align(ga, gb)
    assert r.ok and _accurate(r, gb, true, 0.04)


# --------------------------------------------------------------------------- real maps

def _real(name):
    path = os.path.join(DATA, name, "map.yaml")
    if not os.path.isfile(path):
        pytest.skip("real map data not found: %s" % path)
    return load_map(path)


def test_real_same_arena_rotated_copy():
    """tiz_02_rotated is tiz_02 rotated about the picture centre (the map origin)."""
    r = align(_real("tiz_02"), _real("tiz_02_rotated"))
    assert r.ok, r.reason
    assert math.hypot(r.x, r.y) < 0.15
    assert abs(r.theta) > 0.5


def test_real_hector_mission_pair():
    r = align(_real("hector_go_2011_mission_4_1"), _real("hector_go_2011_mission_4_2"))
    assert r.ok, r.reason
    assert math.hypot(r.x, r.y) < 0.2 and abs(r.theta) < math.radians(2)


def test_real_two_robot_rc15_pair():
    """hector1 vs hector2 of the RoboCup 2015 test; true pose in bench/data."""
    import json
    with open(os.path.join(os.path.dirname(__file__), "..", "..", "bench", "data",
                           "mapstitch_true_transforms.json")) as f:
        truth = json.load(f)["hector1_rc15_test_01/hector2_rc15_test_02"]
    r = align(_real("hector1_rc15_test_01"), _real("hector2_rc15_test_02"))
    assert r.ok, r.reason
    assert math.hypot(r.x - truth["x"], r.y - truth["y"]) < 0.15
    assert abs(r.theta - truth["theta"]) < math.radians(1.0)


def test_real_different_arenas_rejected():
    r = align(_real("hector1_rc15_test_01"), _real("hector_go_2011_mission_4_1"))
    assert not r.ok
    r = align(_real("tiz_01"), _real("hector_go_2011_mission_2_1"))
    assert not r.ok


def test_featureless_corridor_is_rejected_as_degenerate():
    """Two robots in one long straight corridor: the slide along it is unobservable."""
    res = 0.05
    d = np.full((200, 800), -1, np.int8)
    d[90:130, :] = 0           # 2 m wide, 40 m long corridor
    d[88:90, :] = 100
    d[130:132, :] = 100
    world = Grid(d, res)
    ga = view(world, (2.0, 4.0, 18.0, 7.0), (0.0, 0.0, 0.3), res)
    gb = view(world, (8.0, 4.0, 26.0, 7.0), (1.0, 2.0, -1.1), res)
    r = align(ga, gb)
    assert not r.ok, r


def _corridor_room():
    """A 4 m x 3 m room at 0.05 m: free inside, 1-cell walls, unknown around."""
    d = np.full((80, 100), -1, np.int8)
    d[10:70, 10:90] = 0
    d[10, 10:90] = d[69, 10:90] = 100
    d[10:70, 10] = d[10:70, 89] = 100
    return Grid(d, 0.05, (0.0, 0.0, 0.0))


@pytest.mark.parametrize("a_first", [True, False])
def test_walls_the_other_robot_did_not_see_do_not_count_against_the_wall_match(a_first):
    from mrslam import align as malign
    gb = _corridor_room()
    ga = gb.copy()
    ga.data[68, 11:89] = 100         # A saw the top wall a cell thicker, on what B saw as free
    gb.data[69, 30:70] = -1          # B lost 2 m of that wall (unknown); its free cells below stay
    if not a_first:                  # the same with the maps' roles swapped
        ga, gb = gb, ga
    eye, zero = np.eye(2), np.zeros(2)
    old = AlignParams(wall_edge_unknown=False)
    new = AlignParams()
    sc_old = malign._score(malign._Work(ga, 0.05, old), malign._Work(gb, 0.05, old), eye, zero, old)
    sc_new = malign._score(malign._Work(ga, 0.05, new), malign._Work(gb, 0.05, new), eye, zero, new)
    assert sc_new["wall_match"] == pytest.approx(1.0)
    assert sc_old["wall_match"] < sc_new["wall_match"]
    assert sc_new["matched_walls"] == sc_old["matched_walls"]   # only the count of the unmatched changes
    # the polish's point look-up scorer applies the same rule
    for prm, sc in ((old, sc_old), (new, sc_new)):
        c = malign._Pair(ga, gb, prm)
        assert c.quick_scorer(eye, zero)(eye, zero) == pytest.approx(sc["score"], rel=0.02)
    if not a_first:
        return
    # a wall of A across B's free space, away from B's unknown cells, still counts against
    gc = ga.copy()
    gc.data[40, 30:70] = 100         # a partition only A has
    sc = malign._score(malign._Work(gc, 0.05, new), malign._Work(ga, 0.05, new), eye, zero, new)
    n_a = np.count_nonzero(gc.data == 100)
    assert sc["wall_match"] == pytest.approx((np.count_nonzero(ga.data == 100) * 2) /
                                            (np.count_nonzero(ga.data == 100) + n_a))


def _feature_supported_pair(buildings, n_inliers):
    """(the _Pair, its AlignParams, the best ranked row) of the first of ten 70 %-overlap pairs
    of buildings[0] whose best first-pass placement has at least n_inliers feature inliers
    and is accepted."""
    from mrslam import align as malign
    rng = np.random.default_rng(5)
    for _ in range(10):
        ga, gb, _, _ = make_pair(buildings[0], rng, 0.7)
        p = AlignParams()
        c = malign._Pair(ga, gb, p)
        scored = malign._rank(c, malign._primary_candidates(c, p), p)
        if scored[0][3] >= n_inliers and malign._decide(c, scored, p).ok:
            return c, p, scored[0]
    pytest.fail("no feature-supported pair found")


def test_a_runner_up_held_by_the_same_feature_inliers_is_not_an_ambiguity(buildings):
    """Two placements a little apart that the same feature correspondences support (ICP
    settling twice on a bent map) are one hypothesis; a placement elsewhere scoring as
    well still makes the result ambiguous."""
    from mrslam import align as malign
    c, p, best = _feature_supported_pair(buildings, 2 * AlignParams().min_inliers)
    r, t = best[1], best[2]
    # the same placement turned about B's matched features by enough to move its
    # translation 1.5x _close's limit (distinct for _close) while the features stay within
    # the RANSAC tolerance
    cen = c.pb[c.inlier_mask(r, t)].mean(0)
    piv = r @ cen + t
    th = 1.5 * 5 * c.res_w / np.hypot(*(t - piv))   # moves the translation by 1.5x _close's limit
    rr = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    r2, t2 = rr @ r, rr @ (t - piv) + piv
    near = c.evaluate(r2, t2, "test")
    far = c.evaluate(r, t + np.array([5.0, 0.0]), "test")
    assert not malign._close(r, t, r2, t2, 5 * c.res_w, math.radians(3))
    for row in (near, far):
        row[0] = 0.95 * best[0]
        row[4] = dict(row[4], matched_walls=best[4]["matched_walls"])
    shared = np.count_nonzero(c.inlier_mask(r, t) & c.inlier_mask(r2, t2))
    assert shared >= 0.5 * best[3]
    off = AlignParams(same_inliers_frac=0.0)
    assert "ambiguous" in malign._decide(c, [best, near], off).reason
    assert malign._decide(c, [best, near], p).ok
    assert "ambiguous" in malign._decide(c, [best, far], p).reason


def _crop(g, c0, c1, r0, r1):
    """Columns c0:c1, rows r0:r1 of an axis-aligned grid, as a grid with its own origin."""
    ox, oy, _ = g.origin
    return Grid(g.data[r0:r1, c0:c1].copy(), g.resolution, (ox + c0 * g.resolution, oy + r0 * g.resolution, 0.0))


def _decoy_case(world, symmetric):
    d = world.data
    h, w = d.shape
    if symmetric:   # the building's left half and its mirror image
        d = np.concatenate([d[:, : w // 2], d[:, : w // 2][:, ::-1]], axis=1)
        h, w = d.shape
    ga = Grid(d.copy(), world.resolution, (0.0, 0.0, 0.0))
    gb = _crop(ga, int(0.05 * w), int(0.4 * w), int(0.1 * h), int(0.9 * h))
    # the wall evidence asked for is out of reach (1.5x B's own walls): the result is
    # rejected for its matched walls alone, and the decoy test decides
    p = AlignParams(min_matched_wall_m=1e9, min_matched_wall_frac=1.5, decoy_wall_factor=0.5)
    return ga, gb, p


def test_the_mirror_decoy_accepts_a_placement_short_only_of_matched_walls(buildings):
    ga, gb, p = _decoy_case(buildings[1], symmetric=False)
    off = align(ga, gb, AlignParams(**{**p.__dict__, "decoy_ratio": 0.0}))
    assert not off.ok and "matched walls" in off.reason
    res = align(ga, gb, p)
    assert res.ok, res.reason
    assert res.extra["accepted_on"] == "decoy" and res.extra["fallback"]
    assert res.extra["need_walls_m"] == pytest.approx(p.decoy_wall_factor * res.extra["need_walls_strict_m"])
    assert res.extra["score"] >= p.decoy_ratio * res.extra["decoy_score"]
    # B's grid lies in the same map frame as A's (its origin says where): the identity
    assert abs(res.x) < 0.05 and abs(res.y) < 0.05 and abs(res.theta) < 0.01


def test_the_mirror_decoy_rejects_where_the_mirror_image_fits_as_well(buildings):
    # in a mirror-symmetric building B's mirror image has its own true place in A: what B's
    # placement shows, a coincidence of the same walls could show too
    ga, gb, p = _decoy_case(buildings[1], symmetric=True)
    res = align(ga, gb, p)
    assert not res.ok
    assert res.extra["decoy_score"] * p.decoy_ratio > res.extra["decoy_tested_score"]
    assert "decoy" in res.reason


def test_beyond_a_grids_edge_is_unknown_for_the_wall_match():
    """B's grid ends where A has a wall (B's free cells run to its edge): beyond B's edge is
    unknown, so A's wall there counts neither way, in the full score and in the look-up
    scorer alike."""
    from mrslam import align as malign
    ga = _corridor_room()
    gb = _crop(ga, 0, 60, 0, 80)
    gb.data[:, 57:] = np.where(gb.data[:, 57:] >= 0, 0, -1)   # no wall seen at B's cut edge
    ga.data[10:70, 59] = 100                                  # A has a wall just there
    ox = gb.origin[0]
    eye = np.eye(2)
    t = np.array([ox, 0.0])
    p = AlignParams()
    c = malign._Pair(ga, gb, p)
    sc = malign._score(c.wa, c.wb, eye, t, p)
    assert c.quick_scorer(eye, t)(eye, t) == pytest.approx(sc["score"], rel=0.02)


def _bare_pair(pa, pb, p):
    """A _Pair holding only the feature matches (pa[k] in A matched with pb[k] in B)."""
    from mrslam import align as malign
    c = object.__new__(malign._Pair)
    c.p, c.res_w = p, 0.05
    c.tol = p.ransac_tolerance * c.res_w
    c.pa, c.pb = np.asarray(pa, float), np.asarray(pb, float)
    return c


def _turn(th, pts, piv):
    rr = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    return (pts - piv) @ rr.T + piv


def test_feature_inliers_are_counted_at_their_own_fit_when_it_is_the_same_placement():
    """The walls' fit (r, t) lies beside the features' own fit (a bent map): one of five
    matches falls just outside the RANSAC tolerance at (r, t) but inside it at the
    matches' least-squares fit, which moves them by less than the tolerance. A fit that
    is another placement (turned 5 deg) does not lend its matches."""
    p = AlignParams()
    tol = p.ransac_tolerance * 0.05
    pb = 5.0 * np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0], [2.0, 2.0], [4.0, 1.0]])
    r, t = np.eye(2), np.zeros(2)
    # the features' placement: turned 0.8 deg about the matches' centroid, so the farthest
    # match (at 20, 5) lies about 1.1 x tol from where (r, t) puts it
    pa = _turn(math.radians(0.8), pb, pb.mean(0))
    d = np.hypot(*(pa - pb).T)
    assert d.max() > tol and d.max() < 2 * tol and np.sum(d < tol) == 4
    assert np.count_nonzero(_bare_pair(pa, pb, AlignParams(inlier_refit=False)).inlier_mask(r, t)) == 4
    assert np.count_nonzero(_bare_pair(pa, pb, p).inlier_mask(r, t)) == 5
    # the refit lends only matches near (r, t): a tight cluster fits a turn of 1.7 deg that
    # also fits three matches 15 m away, which (r, t) misses by 3x the tolerance
    cl = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [15.0, 0.5], [15.0, -0.5], [15.5, 0.0]])
    c = _bare_pair(_turn(math.radians(1.7), cl, cl[:4].mean(0)), cl, p)
    assert np.count_nonzero(c._fits(r, t, tol)) == 4 and np.count_nonzero(c._fits(r, t, 2 * tol)) == 4
    assert np.count_nonzero(c.inlier_mask(r, t)) == 4
    # the same in a small cluster of matches, whose fit is turned 5 deg (more than the
    # degeneracy test's turn): another placement, which lends none
    small = 0.16 * pb
    c = _bare_pair(_turn(math.radians(5.0), small, small.mean(0)), small, p)
    assert np.count_nonzero(c._fits(r, t, tol)) == 4 and np.count_nonzero(c._fits(r, t, 2 * tol)) == 5
    assert np.count_nonzero(c.inlier_mask(r, t)) == 4


def test_the_second_chance_also_correlates_on_a_finer_cell(monkeypatch, buildings):
    """The second chance's correlative search runs at the first pass' cell and again at
    fallback_correlation_max_cells, ranked apart (a group each): on a large map the first
    pass' cell (span / correlation_max_cells) is 0.3-0.4 m, where dense walls anywhere
    outscore a small true overlap."""
    from mrslam import align as malign
    ga, gb, _, _ = make_pair(buildings[0], np.random.default_rng(3), 0.5)
    p = AlignParams(correlation_max_cells=100, fallback_correlation_max_cells=300)
    assert p.fallback_correlation_cells < p.correlation_cells
    c = malign._Pair(ga, gb, p)
    cells = []
    real = malign._correlative_hypotheses

    def spy(wa, wb, q, rotations):
        cells.append((q.correlation_max_cells, malign._correlation_cell(wa, wb, q)))
        return real(wa, wb, q, rotations)
    monkeypatch.setattr(malign, "_correlative_hypotheses", spy)
    malign._primary_candidates(c, p)
    groups = malign._fallback_candidates(c, p)
    assert [k for k, _ in cells] == [100, 100, 300]
    ext = max(c.wa.cls.shape[0] * c.wa.sy, c.wa.cls.shape[1] * c.wa.sx, c.wb.cls.shape[0] * c.wb.sy,
              c.wb.cls.shape[1] * c.wb.sx)
    assert cells[2][1] == pytest.approx(max(p.fallback_correlation_cells * c.wa.res, ext / 300))
    assert cells[2][1] < cells[1][1]
    assert len(groups) == 2 and groups[1] and all(g[3] == "correlation3" for g in groups[1])
    # off, or no finer than the first pass' cell: one group
    for q in (AlignParams(correlation_max_cells=100, fallback_correlation_max_cells=0),
              AlignParams(correlation_max_cells=100, fallback_correlation_max_cells=100,
                          fallback_correlation_cells=p.correlation_cells)):
        assert len(malign._fallback_candidates(malign._Pair(ga, gb, q), q)) == 1


def test_a_wall_next_to_the_other_maps_unknown_cells_is_no_conflict():
    """B lost 2 m of the room's top wall (unknown; its free cells run up to it). A saw that
    wall a cell lower, on B's free cells and away from B's other walls: without the edge
    rule those are conflicts, with it they count neither way (as for the wall match). A
    partition only A has, across B's free space, is a conflict either way."""
    from mrslam import align as malign
    gb = _corridor_room()
    ga = gb.copy()
    ga.data[69, 30:70] = 0
    ga.data[68, 30:70] = 100          # A's top wall a cell lower where B lost it
    gb.data[69, 30:70] = -1
    eye, zero = np.eye(2), np.zeros(2)

    def score(a, b, prm):
        return malign._score(malign._Work(a, 0.05, prm), malign._Work(b, 0.05, prm), eye, zero, prm)
    old, new = AlignParams(conflict_edge_unknown=False), AlignParams()
    assert score(ga, gb, old)["conflicts"] >= 30
    assert score(ga, gb, new)["conflicts"] == 0
    assert score(gb, ga, new)["conflicts"] == 0      # the roles swapped
    gc = ga.copy()
    gc.data[40, 30:70] = 100          # a partition only A has
    for prm in (old, new):
        assert score(gc, gb, prm)["conflicts"] - score(ga, gb, prm)["conflicts"] == 40


def test_a_sliver_does_not_make_a_feature_supported_placement_ambiguous(buildings):
    """Walls laid back to back on a sliver of overlap, scoring as well as the best, are no
    other explanation of the maps when the features support the best placement; dense
    evidence alone (fewer than min_inliers) must still beat them, sliver or not."""
    from mrslam import align as malign
    c, p, best = _feature_supported_pair(buildings, AlignParams().min_inliers)
    sliver = c.evaluate(best[1], best[2] + np.array([5.0, 0.0]), "test")
    sliver[0] = 0.95 * best[0]
    sliver[4] = dict(sliver[4], matched_walls=best[4]["matched_walls"], n_both=0)
    assert c.sliver(sliver[4])
    assert malign._decide(c, [best, sliver], p).ok
    assert "ambiguous" in malign._decide(c, [best, sliver], AlignParams(supported_ignores_slivers=False)).reason
    # the same placement with too few feature inliers: the sliver counts
    few = list(best)
    few[3] = p.min_inliers - 1
    res = malign._decide(c, [few, sliver], p)
    assert "ambiguous" in res.extra["failed"] and res.extra["runner_ratio"] == pytest.approx(0.95)
    # and so does a sliver the features support too
    held = list(sliver)
    held[3] = p.min_inliers
    assert "ambiguous" in malign._decide(c, [best, held], p).extra["failed"]
