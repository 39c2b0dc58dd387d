"""Kinematics, odometry noise model, route following and cmd_vel (mrslam.sim)."""

import math

import numpy as np
import pytest

from mrslam.mapio import Grid
from mrslam.sim import Odometry, Simulator, parse_world
from mrslam.sim.robot import arc, wrap

RES = 0.02
ZERO_NOISE = {"alpha1": 0.0, "alpha2": 0.0, "alpha3": 0.0, "alpha4": 0.0}


def room(w=6.0, h=4.0, boxes=()):
    d = np.zeros((int(round(h / RES)), int(round(w / RES))), np.int8)
    d[:5, :] = d[-5:, :] = d[:, :5] = d[:, -5:] = 100
    for x0, y0, x1, y1 in boxes:
        d[int(round(y0 / RES)):int(round(y1 / RES)), int(round(x0 / RES)):int(round(x1 / RES))] = 100
    return Grid(d, RES, (0.0, 0.0, 0.0))


def world(robots, grid=None):
    return parse_world({"robots": robots}, path="mem.world.yaml", grid=grid or room())


def compose_inv(a, b):
    """a^-1 * b for poses (x, y, theta)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    c, s = math.cos(a[2]), math.sin(a[2])
    return (c * dx + s * dy, -s * dx + c * dy, wrap(b[2] - a[2]))


def last_odom(msgs, prefix):
    od = [m for m in msgs if isinstance(m, Odometry) and m.prefix == prefix]
    return od[-1]


def test_arc_integration_exact():
    # Quarter circle of radius 1: from (0,0,0) to (1,1,pi/2).
    x, y, th = arc(0.0, 0.0, 0.0, math.pi / 2, math.pi / 2)
    assert (x, y, th) == pytest.approx((1.0, 1.0, math.pi / 2))
    # Many small steps give the same pose.
    p = (0.0, 0.0, 0.0)
    for _ in range(100):
        p = arc(*p, math.pi / 200, math.pi / 200)
    assert p == pytest.approx((1.0, 1.0, math.pi / 2), abs=1e-9)


def test_zero_noise_odometry_equals_true_relative_motion():
    start = {"x": 1.5, "y": 1.0, "theta_deg": 30}
    sim = Simulator(world([{"prefix": "r", "start": start, "odometry": ZERO_NOISE,
                            "route": [[4.0, 2.5], [2.0, 3.0], [1.0, 2.0]]}]), seed=1)
    msgs = sim.run(12.0)
    od = last_odom(msgs, "r")
    truth = sim.true_pose("r")
    rel = compose_inv(sim.odom_origin("r"), truth)
    assert od.pose == pytest.approx(rel, abs=1e-9)
    assert od.frame_id == "r/odom" and od.child_frame_id == "r/base_link"
    assert math.hypot(*rel[:2]) > 1.0          # it really moved


def test_odometry_increment_statistics():
    """Drive 1 m straight, many times: the odometry error matches the model."""
    a3, a2 = 0.004, 0.002                      # trans-from-trans [m^2/m], rot-from-trans [rad^2/m]
    doc = [{"prefix": "r", "start": {"x": 1.0, "y": 2.0, "theta": 0.0},
            "odometry": {"alpha1": 0.0, "alpha2": a2, "alpha3": a3, "alpha4": 0.0, "rate": 50},
            "max_accel": {"v": 1000.0, "w": 1000.0}, "max_speed": {"v": 0.5}, "laser": {"rate": 0.1}}]
    w = world(doc)
    dts, dths = [], []
    for seed in range(300):
        sim = Simulator(w, seed=seed, dt=0.02)
        for _ in range(100):                   # 2 s at 0.5 m/s = 1 m
            sim.set_cmd_vel("r", 0.5, 0.0)
            msgs = sim.step()
        od = last_odom(msgs, "r")
        # Measured path length and heading change of the odometry.
        dths.append(od.theta)
        dts.append(od.x)                       # nearly straight: x ~ distance
    dts, dths = np.array(dts), np.array(dths)
    # Truth: exactly 1 m, no rotation. Var(trans) = a3 * 1 m, Var(rot) = a2 * 1 m.
    assert abs(dts.mean() - 1.0) < 3 * math.sqrt(a3 / 300) + 0.002
    assert dts.var() == pytest.approx(a3, rel=0.25)
    assert abs(dths.mean()) < 3 * math.sqrt(a2 / 300)
    assert dths.var() == pytest.approx(a2, rel=0.25)


def test_rotation_noise_statistics():
    a1, a4 = 0.01, 0.0                         # rot-from-rot [rad^2/rad]
    doc = [{"prefix": "r", "start": {"x": 1.0, "y": 2.0, "theta": 0.0},
            "odometry": {"alpha1": a1, "alpha2": 0.0, "alpha3": 0.0, "alpha4": a4},
            "max_accel": {"w": 1000.0}, "max_speed": {"w": 1.0}, "laser": {"rate": 0.1}}]
    w = world(doc)
    th = []
    for seed in range(300):
        sim = Simulator(w, seed=seed, dt=0.02)
        for _ in range(50):                    # 1 s at 1 rad/s
            sim.set_cmd_vel("r", 0.0, 1.0)
            sim.step()
        th.append(sim.robots["r"].odom[2])
        assert sim.robots["r"].odom[0] == 0.0  # no translation noise from alpha4 = 0
    th = np.array(th)
    assert abs(th.mean() - 1.0) < 3 * math.sqrt(a1 / 300)
    assert th.var() == pytest.approx(a1 * 1.0, rel=0.25)


def test_odometry_twist():
    sim = Simulator(world([{"prefix": "r", "start": {"x": 1.0, "y": 2.0, "theta": 0.0},
                            "odometry": ZERO_NOISE}]), seed=0)
    for _ in range(200):
        sim.set_cmd_vel("r", 0.2, 0.3)
        msgs = sim.step()
    od = [m for m in sim.run(0.1) if isinstance(m, Odometry)]
    # cmd_vel still valid for 0.5 s after the last command.
    assert od[-1].v == pytest.approx(0.2) and od[-1].w == pytest.approx(0.3)


def test_route_reaches_every_waypoint_in_bounded_time():
    route = [[4.5, 1.0], {"x": 4.5, "y": 3.0, "wait": 1.0}, {"x": 1.0, "y": 3.0, "theta_deg": -90},
             [1.0, 1.2]]
    sim = Simulator(world([{"prefix": "r", "start": {"x": 1.0, "y": 1.0, "theta_deg": 0},
                            "odometry": ZERO_NOISE, "route": route}]), seed=0)
    positions = []
    while not sim.mission_done() and sim.time < 60.0:
        sim.step()
        positions.append(sim.true_pose("r"))
    assert sim.mission_done(), "route not finished in 60 s"
    r = sim.robots["r"]
    assert [i for i, _ in r.arrivals] == [0, 1, 2, 3]
    pos = np.array(positions)
    for (i, t), wp in zip(r.arrivals, r.spec.route):
        k = int(round(t / sim.dt)) - 1
        # Stop waypoints within POS_TOL, pass-through ones within the lookahead.
        tol = 0.05 if (wp.wait or wp.theta is not None or i == len(route) - 1) else 0.36
        assert math.hypot(pos[k, 0] - wp.x, pos[k, 1] - wp.y) <= tol + 1e-6
    # Heading waypoint honoured; the robot ends at the last waypoint.
    assert sim.true_pose("r")[:2] == pytest.approx((1.0, 1.2), abs=0.05)
    # It stayed near the legs (no corner cutting beyond the lookahead).
    assert pos[:, 0].max() < 4.5 + 0.2 and pos[:, 1].max() < 3.0 + 0.2


def test_collision_with_wall_holds_robot():
    sim = Simulator(world([{"prefix": "r", "start": {"x": 1.0, "y": 2.0, "theta": 0.0}}],
                          grid=room(boxes=[(2.0, 1.0, 2.2, 3.0)])), seed=0)
    for _ in range(800):
        sim.set_cmd_vel("r", 0.4, 0.0)
        sim.step()
    x = sim.true_pose("r")[0]
    assert 2.0 - 0.18 - 0.02 < x <= 2.0 - 0.18 + 1e-9
    assert sim.robots["r"].blocked
    assert sim.world.caster.circle_free(*sim.true_pose("r")[:2], 0.18)


def test_robots_do_not_drive_into_each_other():
    doc = [{"prefix": "a", "start": {"x": 1.0, "y": 2.0, "theta": 0.0}},
           {"prefix": "b", "start": {"x": 3.0, "y": 2.0, "theta_deg": 180}}]
    sim = Simulator(world(doc), seed=0)
    for _ in range(800):
        sim.set_cmd_vel("a", 0.4, 0.0)
        sim.set_cmd_vel("b", 0.4, 0.0)
        sim.step()
        pa, pb = sim.true_pose("a"), sim.true_pose("b")
        assert math.hypot(pa[0] - pb[0], pa[1] - pb[1]) >= 0.36 - 1e-9
    assert math.hypot(pa[0] - pb[0], pa[1] - pb[1]) < 0.4


def test_cmd_vel_overrides_route_then_stops_until_resumed():
    sim = Simulator(world([{"prefix": "r", "start": {"x": 1.0, "y": 2.0, "theta": 0.0},
                            "route": [[5.0, 2.0]]}]), seed=0)
    sim.run(1.0)
    assert sim.true_velocity("r")[0] > 0.1          # route driving
    sim.set_cmd_vel("r", 0.0, 0.5)
    sim.run(0.4)
    assert sim.true_velocity("r")[1] == pytest.approx(0.5)
    sim.run(1.5)                                   # watchdog: stopped after 0.5 s
    assert sim.true_velocity("r") == pytest.approx((0.0, 0.0))
    p = sim.true_pose("r")
    sim.run(1.0)
    assert sim.true_pose("r") == pytest.approx(p)  # stays stopped
    sim.resume_route("r")
    while not sim.route_done("r") and sim.time < 30:
        sim.step()
    assert sim.true_pose("r")[:2] == pytest.approx((5.0, 2.0), abs=0.05)


def test_speed_and_acceleration_limits():
    sim = Simulator(world([{"prefix": "r", "start": {"x": 1.0, "y": 2.0, "theta": 0.0},
                            "max_speed": {"v": 0.3, "w_deg": 60}, "max_accel": {"v": 0.5}}]), seed=0, dt=0.01)
    sim.set_cmd_vel("r", 2.0, 5.0)
    sim.step()
    assert sim.true_velocity("r")[0] == pytest.approx(0.005)
    for _ in range(100):
        sim.set_cmd_vel("r", 2.0, 5.0)
        sim.step()
    v, w = sim.true_velocity("r")
    assert v == pytest.approx(0.3) and w == pytest.approx(math.radians(60))


def test_looping_route_repeats():
    sim = Simulator(world([{"prefix": "r", "start": {"x": 1.0, "y": 1.0, "theta": 0.0}, "loop": True,
                            "route": [[3.0, 1.0], [3.0, 2.5], [1.0, 2.5], [1.0, 1.0]],
                            "laser": {"rate": 1.0}}]), seed=0)
    sim.run(80.0)
    idx = [i for i, _ in sim.robots["r"].arrivals]
    assert idx[:8] == [0, 1, 2, 3, 0, 1, 2, 3]
    assert not sim.mission_done()


def test_cmd_vel_then_route_resumes_after_timeout():
    sim = Simulator(world([{"prefix": "r", "start": {"x": 1.0, "y": 2.0, "theta": 0.0},
                            "route": [[5.0, 2.0]]}]), seed=0)
    sim.set_cmd_vel("r", 0.0, 0.0, then="route")
    sim.run(0.4)
    assert sim.true_pose("r")[0] == pytest.approx(1.0)
    while not sim.route_done("r") and sim.time < 30:
        sim.step()
    assert sim.true_pose("r")[:2] == pytest.approx((5.0, 2.0), abs=0.05)
    with pytest.raises(ValueError):
        sim.set_cmd_vel("r", 0.1, 0.0, then="later")
