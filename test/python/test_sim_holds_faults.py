"""Simulator: hold waypoints released by a client, laser fault injection (mrslam.sim)."""

import copy
import os

import numpy as np
import pytest

from mrslam.sim import LaserScan, Simulator, WorldError, load_world, parse_world

WORLDS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "worlds")


@pytest.fixture(scope="module")
def arena1():
    return load_world(os.path.join(WORLDS, "arena1.world.yaml"))


def _world(base, robots, **laser):
    doc = {"map": "arena1.yaml", "robots": robots}
    if laser:
        for r in doc["robots"]:
            r["laser"] = dict(laser)
    return parse_world(doc, os.path.join(WORLDS, "hold_test.world.yaml"), base.grid)


def test_hold_waits_for_release_and_keeps_an_early_release(arena1):
    w = _world(arena1, [
        {"prefix": "robot_0", "start": {"x": 1.0, "y": 1.0, "theta_deg": 90},
         "route": [{"x": 1.0, "y": 2.0, "hold": True}, {"x": 1.0, "y": 2.8, "hold": True}, [2.0, 2.8]]}])
    sim = Simulator(w)
    while not sim.holding():
        sim.step()
        assert sim.time < 20
    sim.run(2.0)                                   # (it brakes within its acceleration limit)
    y_hold = sim.true_pose("robot_0")[1]
    assert y_hold == pytest.approx(2.0, abs=0.06)
    sim.run(30.0)                                  # nobody releases it: it stays
    assert sim.holding() == ["robot_0"] and not sim.mission_done()
    assert sim.true_pose("robot_0")[1] == pytest.approx(y_hold, abs=1e-9)
    sim.release("robot_0")
    sim.release("robot_0")                         # kept for the second hold
    sim.run(15.0)
    assert sim.mission_done() and not sim.holding()
    assert sim.true_pose("robot_0")[:2] == pytest.approx((2.0, 2.8), abs=0.06)
    with pytest.raises(KeyError):
        sim.release("robot_9")


def test_hold_must_be_a_boolean(arena1):
    with pytest.raises(WorldError, match="hold"):
        _world(arena1, [{"prefix": "robot_0", "start": {"x": 1.0, "y": 1.0, "theta": 0},
                         "route": [{"x": 1.0, "y": 2.0, "hold": "yes"}]}])


def _scans(w, seconds=2.0, seed=3):
    sim = Simulator(w, seed=seed)
    return [m for m in sim.run(seconds) if isinstance(m, LaserScan)]


def test_laser_faults_inject_nan_and_inf_without_changing_the_rest(arena1):
    robots = [{"prefix": "robot_0", "start": {"x": 1.0, "y": 1.0, "theta_deg": 90}}]
    clean = _scans(_world(arena1, copy.deepcopy(robots)))
    faulty = _scans(_world(arena1, copy.deepcopy(robots), nan_ratio=0.1, inf_ratio=0.05))
    a = np.concatenate([s.ranges for s in clean])
    b = np.concatenate([s.ranges for s in faulty])
    assert np.all(np.isfinite(a))                  # a closed room: every clean beam hits
    nan, inf = np.isnan(b), np.isposinf(b)
    assert nan.mean() == pytest.approx(0.1, abs=0.015)
    assert inf.mean() == pytest.approx(0.05, abs=0.01)
    ok = ~(nan | inf)
    assert np.array_equal(a[ok], b[ok])            # the noise stream is untouched
    again = np.concatenate([s.ranges for s in _scans(_world(arena1, copy.deepcopy(robots), nan_ratio=0.1,
                                                                     inf_ratio=0.05))])
    assert np.array_equal(np.isnan(again), nan)    # deterministic


@pytest.mark.parametrize("laser, msg", [({"nan_ratio": 1.5}, "nan_ratio"), ({"inf_ratio": -0.1}, "inf_ratio"),
                                        ({"nan_ratio": 0.6, "inf_ratio": 0.6}, "<= 1")])
def test_laser_fault_ratios_are_validated(arena1, laser, msg):
    with pytest.raises(WorldError, match=msg):
        _world(arena1, [{"prefix": "robot_0", "start": {"x": 1.0, "y": 1.0, "theta": 0}}], **laser)


def test_park_in_view_world_orders_its_events_by_holds():
    """The filter test's world: robot_1 is out of robot_0's view while both hold, in view once parked."""
    from mrslam.sim import ray_circles_uniform
    w = load_world(os.path.join(WORLDS, "park_in_view.world.yaml"))
    sim = Simulator(w, seed=0)

    def beams_on_robot_1():
        x, y, th = sim.laser_pose("robot_0")
        L = w.robot("robot_0").laser
        walls = w.caster.cast(x, y, th + L.angle_min, L.angle_increment, L.beams, L.range_max)
        r1 = sim.true_pose("robot_1")
        body = ray_circles_uniform(x, y, th + L.angle_min, L.angle_increment, L.beams, [r1[:2]],
                                   [w.robot("robot_1").radius], L.range_max)
        return int(((body < walls) & (body <= L.range_max)).sum())

    while set(sim.holding()) != {"robot_0", "robot_1"}:
        sim.step()
        assert sim.time < 200
    sim.run(1.0)
    assert beams_on_robot_1() == 0
    sim.release("robot_1")
    sim.run(1.0)
    while "robot_1" not in sim.holding():
        sim.step()
        assert sim.time < 300
    assert beams_on_robot_1() >= 10
