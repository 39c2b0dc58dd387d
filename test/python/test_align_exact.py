"""Alignment precision on partial SLAM maps made from exact simulated data
(test/data/align_sim_exact/README.md): the maps' frames are the robots' start poses
to within ~0.1 deg, so an accepted transform must be that close too. Before the
sub-cell refinement of accepted placements (AlignParams.fine) two of these pairs
came out 0.36-0.38 deg off (the validation's score counts walls within 1.5 cells and
is flat near the best fit), and with squared distances instead of the robust loss one
came out 0.17 deg off. Translation: robot_1 / robot_2 come out one cell (0.05 m) apart
along world y whatever the refinement, the cells of walls that the two robots saw from
opposite sides."""

import os

import pytest

from mrslam import geometry
from mrslam.align import AlignParams, align
from mrslam.mapio import load_map
from mrslam.metrics import transform_error
from mrslam.sim.world import load_world

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data", "align_sim_exact")
WORLD = os.path.join(HERE, "..", "..", "worlds", "arena2.world.yaml")


@pytest.fixture(scope="module")
def starts():
    return {r.prefix: r.start for r in load_world(WORLD).robots}


def _map(prefix):
    return load_map(os.path.join(DATA, "arena2_%s.yaml" % prefix))


@pytest.mark.parametrize("a,b", [("robot_0", "robot_1"), ("robot_1", "robot_0"),
                                 ("robot_1", "robot_2"), ("robot_2", "robot_1")])
def test_accepted_transform_is_within_a_tenth_of_a_degree_on_exact_maps(starts, a, b):
    r = align(_map(a), _map(b))
    assert r.ok, r.reason
    dt, dth = transform_error((r.x, r.y, r.theta), geometry.between(starts[a], starts[b]))
    assert dth <= 0.15, (a, b, dth)
    assert dt <= 0.075, (a, b, dt)   # 1.5 cells, the wall tolerance


def test_without_the_refinement_the_plateau_leaves_over_a_third_of_a_degree(starts):
    # the reason for AlignParams.fine: the same pairs, coarse placements
    worst = 0.0
    for a, b in [("robot_0", "robot_1"), ("robot_2", "robot_1")]:
        r = align(_map(a), _map(b), AlignParams(fine=False))
        assert r.ok
        worst = max(worst, transform_error((r.x, r.y, r.theta), geometry.between(starts[a], starts[b]))[1])
    assert worst > 0.3, worst
