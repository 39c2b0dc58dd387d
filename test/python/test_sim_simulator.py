"""Simulator: sensor rates and stamps, determinism, bundled missions (mrslam.sim)."""

import math
import os

import numpy as np
import pytest

from mrslam import metrics
from mrslam.sim import LaserScan, Odometry, Simulator, load_world, ray_circles_uniform

WORLDS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "worlds")


@pytest.fixture(scope="module")
def arena1():
    return load_world(os.path.join(WORLDS, "arena1.world.yaml"))


@pytest.fixture(scope="module")
def arena2():
    return load_world(os.path.join(WORLDS, "arena2.world.yaml"))


def test_rates_stamps_and_fields(arena1):
    sim = Simulator(arena1, seed=0, start_time=100.0)
    assert sim.time == 100.0
    msgs = sim.run(2.0)
    assert sim.time == pytest.approx(102.0)
    for p in ("robot_0", "robot_1"):
        scans = [m for m in msgs if isinstance(m, LaserScan) and m.prefix == p]
        odoms = [m for m in msgs if isinstance(m, Odometry) and m.prefix == p]
        assert len(scans) == 20 and len(odoms) == 100
        assert np.allclose(np.diff([s.stamp for s in scans]), 0.1)
        assert np.allclose(np.diff([o.stamp for o in odoms]), 0.02)
        assert scans[0].stamp == pytest.approx(100.1)
        s = scans[-1]
        assert s.frame_id == p + "/base_laser_link"
        assert len(s.ranges) == 683
        assert s.angle_min == pytest.approx(-math.radians(120))
        assert s.angle_max == pytest.approx(math.radians(120))
        assert s.angle_min + 682 * s.angle_increment == pytest.approx(s.angle_max)
        assert (s.range_min, s.range_max, s.scan_time) == (0.02, 5.6, 0.1)
        # In a closed 4 x 4 m room every beam hits something.
        assert np.all(np.isfinite(s.ranges)) and np.all(s.ranges > 0)


def test_same_seed_same_output(arena1):
    def run(seed):
        sim = Simulator(arena1, seed=seed)
        out = sim.run(3.0)
        return out, sim.robot_poses()

    a, pa = run(7)
    b, pb = run(7)
    c, _ = run(8)
    assert pa == pb
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert type(x) is type(y) and x.stamp == y.stamp
        if isinstance(x, LaserScan):
            assert np.array_equal(x.ranges, y.ranges)
        else:
            assert x.pose == y.pose and (x.v, x.w) == (y.v, y.w)
    sa = [m.ranges for m in a if isinstance(m, LaserScan)]
    sc = [m.ranges for m in c if isinstance(m, LaserScan)]
    assert not all(np.array_equal(x, y) for x, y in zip(sa, sc))


def test_robot_poses_and_grid_for_the_radio_model(arena1):
    sim = Simulator(arena1, seed=0)
    poses = sim.robot_poses()
    assert set(poses) == {"robot_0", "robot_1"}
    assert poses["robot_0"] == pytest.approx((1.0, 1.0, math.pi / 2))
    assert sim.world.grid.resolution == pytest.approx(0.02)
    assert sim.world.grid.data.shape == (200, 200)


def sees(sim, scan, other):
    """Number of beams of ``scan`` that end on ``other``'s body."""
    lx, ly, lth = sim.laser_pose(scan.prefix)
    rq = ray_circles_uniform(lx, ly, lth + scan.angle_min, scan.angle_increment, len(scan.ranges),
                             [sim.true_pose(other)[:2]], [sim.world.robot(other).radius])
    return int(np.sum(np.isfinite(rq) & (scan.true_ranges == rq)))


def observe(seen, sim, scan, every=4):
    """Mark the cells (free and hit) a noise-free scan observed, every ``every``-th beam."""
    lx, ly, lth = sim.laser_pose(scan.prefix)
    ang = lth + scan.angle_min + scan.angle_increment * np.arange(len(scan.ranges))
    f, w = metrics.observed_from_scans(sim.world.grid, [(lx, ly, ang[::every], scan.true_ranges[::every],
                                                         scan.range_max)])
    seen[scan.prefix] |= f | w


def overlap(a, b):
    return float((a & b).sum()) / min(a.sum(), b.sum())


def test_arena2_mission_meetings(arena2):
    """robot_1 parks facing robot_0 for several seconds, then meets robot_2; robot_0 never sees robot_2.

    The pairs that meet have explored a substantial common area by then
    (their maps can be aligned), robot_0 and robot_2 keep more than 6 m apart.
    """
    sim = Simulator(arena2, seed=0, dt=0.02)
    facing = []
    seen = {}
    min02 = math.inf
    cells = {p: np.zeros(arena2.grid.data.shape, bool) for p in sim.prefixes}
    at_meeting = {}
    n = 0
    while not sim.mission_done() and sim.time < 400:
        for m in sim.step():
            if not isinstance(m, LaserScan):
                continue
            n += 1
            if n % 10 == 0:
                observe(cells, sim, m)
            for q in sim.prefixes:
                if q != m.prefix and sees(sim, m, q) >= 3:
                    seen.setdefault((m.prefix, q), []).append(m.stamp)
            if m.prefix == "robot_1":
                for q in ("robot_0", "robot_2"):
                    p0, p1 = sim.true_pose(q), sim.true_pose("robot_1")
                    d = math.hypot(p0[0] - p1[0], p0[1] - p1[1])
                    bearing = math.atan2(p0[1] - p1[1], p0[0] - p1[0])
                    stopped = sim.true_velocity("robot_1") == (0.0, 0.0)
                    off = abs((bearing - p1[2] + math.pi) % (2 * math.pi) - math.pi)
                    if stopped and d < 3.0 and off < 0.1 and sees(sim, m, q) >= 10:
                        if q == "robot_0":
                            facing.append(m.stamp)
                        if q not in at_meeting:
                            at_meeting[q] = (m.stamp, overlap(cells[q], cells["robot_1"]))
        p0, p2 = sim.true_pose("robot_0"), sim.true_pose("robot_2")
        min02 = min(min02, math.hypot(p0[0] - p2[0], p0[1] - p2[1]))
    assert sim.mission_done()
    assert 150 <= sim.time <= 300
    assert len(facing) >= 50, "robot_1 parked facing robot_0 for %.1f s" % (len(facing) / 10)
    assert ("robot_0", "robot_1") in seen and ("robot_1", "robot_0") in seen
    assert ("robot_1", "robot_2") in seen and ("robot_2", "robot_1") in seen
    assert ("robot_0", "robot_2") not in seen and ("robot_2", "robot_0") not in seen
    assert min02 > 6.0
    # robot_1 meets robot_0 first, then robot_2; by each meeting the two maps share at least
    # 30 % of the smaller one.
    assert at_meeting["robot_0"][0] < at_meeting["robot_2"][0]
    for q, (t, ov) in at_meeting.items():
        assert ov >= 0.3, "%s-robot_1 overlap %.2f when they meet at t = %.1f s" % (q, ov, t)


def occupied_edges(grid):
    """Cells on the boundary of obstacles (what a laser sees)."""
    occ = grid.data >= 50
    inner = occ.copy()
    inner[1:-1, 1:-1] = occ[1:-1, 1:-1] & occ[:-2, 1:-1] & occ[2:, 1:-1] & occ[1:-1, :-2] & occ[1:-1, 2:]
    return occ & ~inner


def best_match(a, b, tol):
    """max over translations s of |a within tol cells of b shifted by s| / |b| (FFT correlation)."""
    import cv2
    da = cv2.dilate(a.astype(np.uint8), np.ones((2 * tol + 1, 2 * tol + 1), np.uint8)).astype(float)
    H, W = a.shape[0] + b.shape[0], a.shape[1] + b.shape[1]
    c = np.fft.irfft2(np.fft.rfft2(da, (H, W)) * np.conj(np.fft.rfft2(b.astype(float), (H, W))), (H, W))
    return float(c.max()) / b.sum()


@pytest.mark.parametrize("name", ["arena2", "far_start"])
def test_rooms_are_not_point_symmetric(name):
    """No 180 deg turn (with any shift) of the world lines up most of its walls and furniture again."""
    g = load_world(os.path.join(WORLDS, name + ".world.yaml")).grid
    e = occupied_edges(g)
    h, w = e.shape[0] // 2 * 2, e.shape[1] // 2 * 2
    e = e[:h, :w].reshape(h // 2, 2, w // 2, 2).any(axis=(1, 3))   # 4 cm lattice, 8 cm tolerance
    assert best_match(e, e[::-1, ::-1], 2) < 0.6


def test_meet3_rendezvous_of_three():
    sim = Simulator(load_world(os.path.join(WORLDS, "meet3.world.yaml")), seed=0, dt=0.02)
    best = 0.0
    while not sim.mission_done() and sim.time < 120:
        sim.step()
        p = list(sim.robot_poses().values())
        if all(sim.true_velocity(q) == (0.0, 0.0) for q in sim.prefixes):
            dmax = max(math.hypot(a[0] - b[0], a[1] - b[1]) for i, a in enumerate(p) for b in p[i + 1:])
            if dmax < 1.5:
                best += sim.dt
    assert best >= 5.0   # all three parked together for at least 5 s


def first_sighting_and_end(name):
    sim = Simulator(load_world(os.path.join(WORLDS, name + ".world.yaml")), seed=0, dt=0.02)
    first = None
    while not sim.mission_done() and sim.time < 200:
        for m in sim.step():
            if isinstance(m, LaserScan) and m.prefix == "robot_0" and first is None \
                    and sees(sim, m, "robot_1") >= 3:
                first = m.stamp
    return sim, first


def facing(sim, a, b):
    pa, pb = sim.true_pose(a), sim.true_pose(b)
    bearing = math.atan2(pb[1] - pa[1], pb[0] - pa[0])
    return abs((bearing - pa[2] + math.pi) % (2 * math.pi) - math.pi) < 0.1


def test_far_start_meets_only_late():
    sim, first = first_sighting_and_end("far_start")
    p0, p1 = sim.true_pose("robot_0"), sim.true_pose("robot_1")
    assert math.hypot(*(np.subtract(sim.odom_origin("robot_0")[:2], sim.odom_origin("robot_1")[:2]))) > 8.0
    assert first is not None and first > 30.0
    assert math.hypot(p0[0] - p1[0], p0[1] - p1[1]) < 2.0
    assert facing(sim, "robot_0", "robot_1") and facing(sim, "robot_1", "robot_0")


def test_arena1_robots_end_facing_each_other():
    sim, _ = first_sighting_and_end("arena1")
    assert facing(sim, "robot_0", "robot_1") and facing(sim, "robot_1", "robot_0")


def test_ground_truth_sample(arena1):
    sim = Simulator(arena1, seed=0)
    sim.run(1.0)
    gt = sim.ground_truth("robot_1")
    assert gt.frame_id == "map" and gt.child_frame_id == "robot_1/base_link"
    assert gt.pose == sim.true_pose("robot_1") and (gt.v, gt.w) == sim.true_velocity("robot_1")
