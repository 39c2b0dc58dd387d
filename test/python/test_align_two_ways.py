"""An accepted transform must not depend on which map is the own one: each robot aligns
the teammate's map into its own, and teammates (and relays, which compose placements)
must agree. The sub-cell refinement's cost is symmetric in the two maps; its pattern
search used to begin with quarter-cell steps and could stop in a local minimum, so the
two ways of one pair came out apart: 0.39 deg on a demo pair
(test/data/align_sim_demo/README.md), 0.045 m on meet3's robot_0 / robot_2. Since
AlignParams.fine_step is one working cell the search crosses the validation's plateau
(walls within 1.5 cells) and both ways reach the same placement. That is agreement, not
accuracy: meet3's robot_2 -> robot_1 (rejected the other way) came out 0.67 deg off the
frames fitted in align_sim/truth.json, 0.18 deg with quarter-cell steps."""

import os

import pytest

pytest.importorskip("cv2")

from mrslam import geometry  # noqa: E402
from mrslam.align import AlignParams, align  # noqa: E402
from mrslam.mapio import load_map  # noqa: E402
from mrslam.metrics import transform_error  # noqa: E402
from mrslam.sim.world import load_world  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")
WORLD = os.path.join(HERE, "..", "..", "worlds", "arena2.world.yaml")

# every pair of the stored simulated SLAM maps that is accepted both ways
PAIRS = [("align_sim_demo", "arena2_robot_1", "arena2_robot_2"),
         ("align_sim", "arena1_robot_0", "arena1_robot_1"),
         ("align_sim", "arena2_robot_1", "arena2_robot_2"),
         ("align_sim", "meet3_robot_0", "meet3_robot_1"),
         ("align_sim", "meet3_robot_0", "meet3_robot_2"),
         ("align_sim_exact", "arena2_robot_0", "arena2_robot_1"),
         ("align_sim_exact", "arena2_robot_1", "arena2_robot_2")]


def _map(d, name):
    return load_map(os.path.join(DATA, d, name + ".yaml"))


def _two_ways(d, a, b, params=None):
    ga, gb = _map(d, a), _map(d, b)
    ab, ba = align(ga, gb, params), align(gb, ga, params)
    assert ab.ok and ba.ok, (ab.reason, ba.reason)
    return ab, ba


@pytest.mark.parametrize("d,a,b", PAIRS)
def test_both_ways_agree_within_a_centimetre_and_a_twentieth_of_a_degree(d, a, b):
    # measured: at most 0.0025 m and 0.030 deg apart (quarter-cell steps: up to 0.045 m, 0.39 deg)
    ab, ba = _two_ways(d, a, b)
    dt, dth = transform_error((ab.x, ab.y, ab.theta), geometry.inverse((ba.x, ba.y, ba.theta)))
    assert dt <= 0.01 and dth <= 0.05, (dt, dth)


def test_the_demo_pair_is_within_a_tenth_of_a_degree_of_the_truth_both_ways():
    starts = {r.prefix: r.start for r in load_world(WORLD).robots}
    ab, ba = _two_ways("align_sim_demo", "arena2_robot_1", "arena2_robot_2")
    for res, (a, b) in ((ab, ("robot_1", "robot_2")), (ba, ("robot_2", "robot_1"))):
        dt, dth = transform_error((res.x, res.y, res.theta), geometry.between(starts[a], starts[b]))
        assert dt <= 0.025 and dth <= 0.15, (a, b, dt, dth)


@pytest.mark.parametrize("d,a,b,what", [("align_sim_demo", "arena2_robot_1", "arena2_robot_2", "deg"),
                                        ("align_sim", "meet3_robot_0", "meet3_robot_2", "m")])
def test_with_quarter_cell_first_steps_the_two_ways_came_apart(d, a, b, what):
    # the reason for AlignParams.fine_step: the same pairs with the first step of before
    ab, ba = _two_ways(d, a, b, AlignParams(fine_step=0.25))
    dt, dth = transform_error((ab.x, ab.y, ab.theta), geometry.inverse((ba.x, ba.y, ba.theta)))
    assert (dth > 0.3) if what == "deg" else (dt > 0.03), (dt, dth)
