"""check_placement: a placement found elsewhere (a teammate's alignment of this robot's map,
inverted) judged on this robot's own two maps."""

import math

import numpy as np
import pytest

from mrslam.align import align, check_placement
from mrslam.geometry import compose
from test_align_fixtures import make_building, make_disjoint_pair, make_pair, view


@pytest.fixture(scope="module")
def building():
    return make_building(101)


def test_the_true_placement_passes_with_its_evidence(building):
    rng = np.random.default_rng(3)
    for k, (res_a, res_b) in enumerate(((0.05, 0.05), (0.05, 0.04))):
        ga, gb, true, _ = make_pair(building, rng, 0.5, res_a=res_a, res_b=res_b)
        r = check_placement(ga, gb, true)
        assert r.ok, (k, r.reason)
        assert (r.x, r.y, r.theta) == pytest.approx(true)
        assert r.acceptance > 0.9 and r.overlap_m2 > 10.0 and r.inliers == 0 and not r.reason


def test_what_align_accepts_passes_the_check_too(building):
    ga, gb, _, _ = make_pair(building, np.random.default_rng(5), 0.6)
    r = align(ga, gb)
    assert r.ok, r.reason
    assert check_placement(ga, gb, (r.x, r.y, r.theta)).ok


@pytest.mark.parametrize("offset,test", [((1.0, 0.0, 0.0), "wall match"), ((0.0, 0.0, math.radians(8)), "acceptance"),
                                         ((0.6, -0.8, math.radians(-20)), "acceptance")])
def test_a_wrong_placement_fails_and_says_why(building, offset, test):
    ga, gb, true, _ = make_pair(building, np.random.default_rng(7), 0.5)
    r = check_placement(ga, gb, compose(true, offset))
    assert not r.ok and test in r.reason, r.reason


def test_a_placement_of_maps_that_do_not_overlap_fails(building):
    rng = np.random.default_rng(9)
    for _ in range(3):
        ga, gb = make_disjoint_pair(building, rng, size_m=(12.0, 10.0))
        # where B's map frame would lie on A's: any placement is a guess, none may pass
        for pose in ((0.0, 0.0, 0.0), (2.0, 1.0, 0.5)):
            r = check_placement(ga, gb, pose)
            assert not r.ok, r


def test_a_corridor_slid_along_itself_is_degenerate():
    res = 0.05
    d = np.full((200, 800), -1, np.int8)
    d[90:130, :] = 0
    d[88:90, :] = 100
    d[130:132, :] = 100
    from mrslam.mapio import Grid
    world = Grid(d, res)
    ga = view(world, (2.0, 4.0, 18.0, 7.0), (0.0, 0.0, 0.0), res)
    gb = view(world, (8.0, 4.0, 26.0, 7.0), (0.0, 0.0, 0.0), res)
    r = check_placement(ga, gb, (0.0, 0.0, 0.0))
    assert not r.ok and "degenerate" in r.reason, r.reason


def test_bad_input_is_a_reason_not_an_exception(building):
    from mrslam.mapio import Grid
    ga, gb, true, _ = make_pair(building, np.random.default_rng(1), 0.5)
    assert "not finite" in check_placement(ga, gb, (float("nan"), 0.0, 0.0)).reason
    empty = Grid(np.zeros((0, 4), np.int8), 0.05)
    assert check_placement(empty, gb, true).reason == "map A has no cells (4 x 0)"
    unknown = Grid(np.full((50, 50), -1, np.int8), 0.05)
    assert "no occupied cells" in check_placement(ga, unknown, true).reason


def test_a_placement_short_only_of_discounted_evidence_fails(building):
    """Half a degree and 5 cm off on this pair: acceptance, wall match, overlap, walls and
    conflicts pass, the discounted evidence (wall match^8 x acceptance^16 of the matched walls)
    does not, as in align's validation."""
    rng = np.random.default_rng(3)
    for _ in range(6):
        ga, gb, true, _ = make_pair(building, rng, 0.5)
    r = check_placement(ga, gb, compose(true, (0.05, 0.0, math.radians(0.5))))
    assert not r.ok and r.reason.startswith("discounted evidence") and ";" not in r.reason, r.reason
    assert r.acceptance >= 0.9 and r.wall_match >= 0.65
    assert check_placement(ga, gb, true).ok
