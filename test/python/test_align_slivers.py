"""Slivers of overlap (test/data/align_sim_slivers/README.md): a placement that lays one map's
wall on the other's back to back scores perfectly on almost no overlap. It must neither be the
placement validated (it could never be accepted, and ranked first it sank the true one) nor,
being degenerate, make a dense-only acceptance ambiguous; it still counts in the general
ambiguity test and a dense-only acceptance must outscore it (test_align_cli and
test_align_refine hold the synthetic negatives that this keeps rejected)."""

import os

import pytest

from mrslam import align as malign
from mrslam import geometry
from mrslam.align import AlignParams, align
from mrslam.mapio import load_map
from mrslam.metrics import transform_error
from mrslam.sim.world import load_world

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data", "align_sim_slivers")
WORLDS = os.path.join(HERE, "..", "..", "worlds")


def _case(world, a, b):
    starts = {r.prefix: r.start for r in load_world(os.path.join(WORLDS, world + ".world.yaml")).robots}
    ga = load_map(os.path.join(DATA, "%s_%s.yaml" % (world, a)))
    gb = load_map(os.path.join(DATA, "%s_%s.yaml" % (world, b)))
    return ga, gb, geometry.between(starts[a], starts[b])


PAIRS = [("arena2", "robot_0", "robot_1"), ("arena2", "robot_1", "robot_0"),
         ("far_start", "robot_0", "robot_1"), ("far_start", "robot_1", "robot_0")]


@pytest.mark.parametrize("world,a,b", PAIRS)
def test_true_placement_accepted_despite_a_sliver(world, a, b):
    ga, gb, true = _case(world, a, b)
    res = align(ga, gb)
    assert res.ok, res.reason
    dt, dth = transform_error((res.x, res.y, res.theta), true)
    assert dt <= 0.075 and dth <= 0.2, (dt, dth)


def test_sliver_is_degenerate_and_the_true_placement_is_not():
    ga, gb, true = _case("far_start", "robot_0", "robot_1")
    p = AlignParams()
    res = align(ga, gb, p)
    assert res.ok
    assert res.extra["degeneracy"] <= p.dense_only_max_degeneracy
    # the strict test of the dense-only acceptance saw a distinct runner-up above its
    # limit that is degenerate, and none that is not
    assert res.extra["runner_ratio"] > p.dense_only_ambiguity
    assert res.extra["dense_runner_ratio"] <= p.dense_only_ambiguity
    assert res.inliers < p.min_inliers


@pytest.mark.parametrize("a,b", [("robot_0", "robot_1"), ("robot_1", "robot_0")])
def test_with_slivers_ranked_by_score_alone_the_arena2_pair_is_rejected(monkeypatch, a, b):
    # with the wall match that counts every unmatched wall on the other map's known cells
    # (wall_edge_unknown off, as before session 10) and ranked by score alone, the slivers
    # take the full refinement's two places, the true placement (unrefined, 0.3 deg off)
    # scores below them, and a sliver is what gets validated: rejected, for its own lack of
    # overlap
    ga, gb, _ = _case("arena2", a, b)
    monkeypatch.setattr(malign._Pair, "rank_key", lambda self, row: -row[0])
    res = align(ga, gb, AlignParams(wall_edge_unknown=False))
    assert not res.ok and "overlap" in res.reason


@pytest.mark.parametrize("a,b", [("robot_0", "robot_1"), ("robot_1", "robot_0")])
def test_with_the_edge_tolerant_wall_match_the_true_placement_outscores_the_slivers(monkeypatch, a, b):
    # the walls one robot saw and the other did not (its free cells end next to its unknown
    # ones) no longer discount the true placement: ranked by score alone it is still the
    # one validated, and accepted
    ga, gb, true = _case("arena2", a, b)
    monkeypatch.setattr(malign._Pair, "rank_key", lambda self, row: -row[0])
    res = align(ga, gb)
    assert res.ok, res.reason
    dt, dth = transform_error((res.x, res.y, res.theta), true)
    assert dt <= 0.075 and dth <= 0.2, (dt, dth)


def test_far_start_with_degenerate_runner_ups_counted_is_rejected(monkeypatch):
    ga, gb, _ = _case("far_start", "robot_0", "robot_1")
    monkeypatch.setattr(malign, "_degeneracy", lambda c, r, t, score, p: (0.0, 0.0, 0.0))
    res = align(ga, gb)   # every runner-up now looks distinct (and the best one sharp)
    assert not res.ok and "inliers" in res.reason
