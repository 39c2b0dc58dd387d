"""Alignment of real partial SLAM maps of the simulated worlds (small rooms).

The maps in test/data/align_sim come from one demo run per world; their
true frames in the world were fitted independently of the aligner (dense
chamfer search of each map on the world map, see truth.json). These maps
are small (4x4 m, 5x5 m, 13x9 m worlds): the evidence thresholds must scale
with the maps, and a pair without real overlap must still be rejected.
"""

import json
import math
import os

import pytest

from mrslam import geometry
from mrslam.align import AlignParams, align
from mrslam.mapio import load_map

DATA = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "align_sim")
with open(os.path.join(DATA, "truth.json")) as _f:
    TRUTH = json.load(_f)["maps"]

# overlapping pairs: robots of one world whose maps share rooms (each is
# tried in both directions, as each robot aligns the teammate's map to its own);
# must_find: found in at least one direction (meet3's robot_1 and robot_2 see the
# symmetric room from opposite sides and few features match; before the polish of
# placements a turned placement kept too much of the evidence and both directions
# were rejected)
POSITIVE = [("arena1_robot_0", "arena1_robot_1", True), ("arena2_robot_1", "arena2_robot_2", True),
            ("meet3_robot_0", "meet3_robot_1", True), ("meet3_robot_0", "meet3_robot_2", True),
            ("meet3_robot_1", "meet3_robot_2", True)]
# pairs with no true overlap: arena2's robot_0 and robot_2 explore opposite ends
# (their maps share < 1 m^2), and maps of different worlds
NEGATIVE = [("arena2_robot_0", "arena2_robot_2"), ("arena2_robot_2", "arena2_robot_0"),
            ("arena1_robot_0", "meet3_robot_1"), ("meet3_robot_2", "arena1_robot_1"),
            ("arena2_robot_1", "meet3_robot_0"), ("meet3_robot_0", "arena2_robot_2"),
            ("arena1_robot_1", "arena2_robot_1")]


def _map(name):
    return load_map(os.path.join(DATA, name + ".yaml"))


def _truth(a, b):
    return geometry.between(TRUTH[a]["frame"], TRUTH[b]["frame"])


def test_fixture_frames_are_close_to_the_start_poses():
    # the fitted frames are the SLAM maps' frames: near the robots' start poses
    for name, t in TRUTH.items():
        dx = math.hypot(t["frame"][0] - t["start"][0], t["frame"][1] - t["start"][1])
        dth = abs(math.degrees(math.remainder(t["frame"][2] - t["start"][2], 2 * math.pi)))
        assert dx < 0.2 and dth < 3.5, name


@pytest.mark.parametrize("a,b,must_find", POSITIVE)
def test_sim_pairs_align_within_10cm_and_1deg(a, b, must_find):
    # a small symmetric room may stay ambiguous in one direction (then the
    # pair is rejected, which is safe), but every accepted transform must be
    # right and every pair must be found in at least one direction
    found = 0
    for x, y in ((a, b), (b, a)):
        res = align(_map(x), _map(y), AlignParams())
        if not res.ok:
            continue
        found += 1
        tx, ty, tth = _truth(x, y)
        assert math.hypot(res.x - tx, res.y - ty) < 0.1, (x, y)
        assert abs(math.degrees(math.remainder(res.theta - tth, 2 * math.pi))) < 1.0, (x, y)
    assert found >= 1 or not must_find, res.reason


@pytest.mark.parametrize("a,b", NEGATIVE)
def test_sim_pairs_without_overlap_are_rejected(a, b):
    res = align(_map(a), _map(b), AlignParams())
    assert not res.ok, (res.x, res.y, res.theta)
    assert res.reason
