"""Simulator time and frame consistency, checked the way a ROS consumer uses the samples.

A SLAM node gets a scan, looks up odom -> base_link at the scan's stamp and the
mounting base_link -> base_laser_link, and puts beam i at angle_min + i *
angle_increment (REP 103/117, counter-clockwise). These tests do exactly that
with the simulator's own samples of a moving, turning robot whose laser is
mounted off-centre and rotated, and check that the endpoints land on the world's
walls, that the scan was ray-cast from the pose of its stamp, and that odometry
and ground truth samples of one instant agree.
"""

import math
import os

import numpy as np
import pytest

from mrslam.sim import LaserScan, Odometry, Simulator, load_world
from mrslam.sim.robot import wrap

WORLDS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "worlds")


def compose(a, b):
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


@pytest.fixture
def mounted_world():
    """arena2 with zero noise and the laser 0.15 m forward, 0.05 m left, turned 10 deg."""
    w = load_world(os.path.join(WORLDS, "arena2.world.yaml"))
    for spec in w.robots:
        spec.laser.noise_std = 0.0
        spec.laser.pose = (0.15, 0.05, math.radians(10.0))
        o = spec.odometry
        o.alpha1 = o.alpha2 = o.alpha3 = o.alpha4 = 0.0
    return w


def _run_with_truth(sim, duration):
    """Samples of ``duration`` s with all ground-truth poses of the step that emitted them."""
    out = []
    for _ in range(int(round(duration / sim.dt))):
        # one step's odometry before its scans (as sim_node publishes them)
        for m in sorted(sim.step(), key=lambda m: isinstance(m, LaserScan)):
            out.append((m, sim.robot_poses(), sim.time))
    return out


def test_scan_stamp_is_the_time_of_the_pose_it_was_cast_from(mounted_world):
    sim = Simulator(mounted_world, seed=3)
    occ = mounted_world.grid.data >= 50
    res = mounted_world.grid.resolution
    odom_at = {}
    checked = turning = 0
    for m, poses, now in _run_with_truth(sim, 30.0):
        truth = poses[m.prefix]
        assert m.stamp == pytest.approx(now, abs=1e-9)   # stamped with the sim time of its step
        if isinstance(m, Odometry):
            odom_at[(m.prefix, round(m.stamp, 6))] = m
            continue
        # the consumer's view: odometry at the scan's stamp (zero noise: start * odom = truth)
        o = odom_at.get((m.prefix, round(m.stamp, 6)))
        assert o is not None, "no odometry sample at the scan's stamp %.3f" % m.stamp
        base = compose(sim.odom_origin(m.prefix), o.pose)
        assert base[0] == pytest.approx(truth[0], abs=1e-6)
        assert base[1] == pytest.approx(truth[1], abs=1e-6)
        assert wrap(base[2] - truth[2]) == pytest.approx(0.0, abs=1e-9)
        if abs(o.w) > 0.5:
            turning += 1
        lx, ly, lth = compose(base, mounted_world.robot(m.prefix).laser.pose)
        a = lth + m.angle_min + m.angle_increment * np.arange(len(m.ranges))
        assert m.angle_min + (len(m.ranges) - 1) * m.angle_increment == pytest.approx(m.angle_max)
        r = m.ranges.astype(float)
        hit = np.isfinite(r) & (r > 0)
        r = np.where(hit, r, 0.0)
        body = _near_teammate(sim, poses, m.prefix, lx + r * np.cos(a), ly + r * np.sin(a))
        sel = hit & ~body     # teammates' bodies are not in the grid
        # 4 mm short of each endpoint is free space; the endpoint itself is on the
        # boundary of an obstacle cell (one of the cells within 1e-5 m of it is occupied)
        px, py = lx + (r - 0.004) * np.cos(a), ly + (r - 0.004) * np.sin(a)
        free = ~occ[_cell(py, res, occ.shape[0]), _cell(px, res, occ.shape[1])]
        assert free[sel].all(), "beam endpoints behind free space (t = %.2f)" % m.stamp
        px, py = lx + r * np.cos(a), ly + r * np.sin(a)
        on_wall = np.zeros(r.shape, bool)
        for dx in (-1e-5, 1e-5):
            for dy in (-1e-5, 1e-5):
                on_wall |= occ[_cell(py + dy, res, occ.shape[0]), _cell(px + dx, res, occ.shape[1])]
        assert on_wall[sel].all(), "%d beam endpoints not on a wall (t = %.2f)" % (
            np.count_nonzero(sel & ~on_wall), m.stamp)
        checked += 1
    assert checked >= 3 * 290 and turning >= 10


def _cell(v, res, n):
    return np.clip(np.floor(v / res).astype(int), 0, n - 1)


def _near_teammate(sim, poses, prefix, px, py):
    near = np.zeros(px.shape, bool)
    for q, (x, y, _) in poses.items():
        if q != prefix:
            near |= np.hypot(px - x, py - y) < sim.robots[q].spec.radius + 0.01
    return near


def test_scan_is_cast_from_its_stamps_pose_not_the_previous_step(mounted_world):
    """A turning robot: the scan equals a fresh cast at the stamp's pose, and differs from
    one cast a physics step earlier (so an off-by-one-step would be caught)."""
    sim = Simulator(mounted_world, seed=0)
    p = "robot_0"
    sim.set_cmd_vel(p, 0.0, math.radians(90.0), timeout=10.0)
    prev_pose = None
    for _ in range(200):
        before = sim.laser_pose(p)
        for m in sim.step():
            if isinstance(m, LaserScan) and m.prefix == p:
                L = mounted_world.robot(p).laser
                x, y, th = sim.laser_pose(p)
                now = sim.world.caster.cast(x, y, th + L.angle_min, L.angle_increment, L.beams, L.range_max)
                prev = sim.world.caster.cast(before[0], before[1], before[2] + L.angle_min,
                                             L.angle_increment, L.beams, L.range_max)
                t = np.where(np.isfinite(m.true_ranges), m.true_ranges, -1)
                assert np.allclose(t, np.where(np.isfinite(now), now, -1), atol=1e-9)
                if abs(sim.true_velocity(p)[1]) > 1.0:
                    assert not np.allclose(t, np.where(np.isfinite(prev), prev, -1), atol=1e-3)
                    prev_pose = before
    assert prev_pose is not None


def test_odometry_and_ground_truth_of_one_instant_agree_with_noise_off(mounted_world):
    sim = Simulator(mounted_world, seed=1)
    n = 0
    for m, poses, now in _run_with_truth(sim, 20.0):
        truth = poses[m.prefix]
        if isinstance(m, Odometry):
            assert m.stamp == pytest.approx(now, abs=1e-9)
            base = compose(sim.odom_origin(m.prefix), m.pose)
            assert math.hypot(base[0] - truth[0], base[1] - truth[1]) < 1e-6
            assert abs(wrap(base[2] - truth[2])) < 1e-6
            n += 1
    assert n == 3 * 20 * 50
