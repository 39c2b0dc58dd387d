"""Ray casting of mrslam.sim against analytic cases and a reference DDA."""

import math

import numpy as np
import pytest

from mrslam.mapio import Grid
from mrslam.sim import GridRayCaster, Simulator, parse_world, ray_circles, ray_circles_uniform

RES = 0.02


def room(w=4.0, h=3.0, boxes=()):
    """Grid with 0.1 m walls around and boxes (x0, y0, x1, y1) [m]."""
    d = np.zeros((int(round(h / RES)), int(round(w / RES))), np.int8)
    k = int(round(0.1 / RES))
    d[:k, :] = d[-k:, :] = d[:, :k] = d[:, -k:] = 100
    for x0, y0, x1, y1 in boxes:
        d[int(round(y0 / RES)):int(round(y1 / RES)), int(round(x0 / RES)):int(round(x1 / RES))] = 100
    return Grid(d, RES, (0.0, 0.0, 0.0))


def dda_reference(data, res, x, y, a, rmax):
    """Scalar Amanatides-Woo traversal: exact range to the first cell >= 50."""
    H, W = data.shape
    ox, oy = x / res, y / res
    dx, dy = math.cos(a), math.sin(a)
    ix, iy = int(math.floor(ox)), int(math.floor(oy))
    sx, sy = (1 if dx > 0 else -1), (1 if dy > 0 else -1)
    tdx = abs(1 / dx) if dx else math.inf
    tdy = abs(1 / dy) if dy else math.inf
    tx = ((ix + (dx > 0)) - ox) / dx if dx else math.inf
    ty = ((iy + (dy > 0)) - oy) / dy if dy else math.inf
    t = 0.0
    while t * res <= rmax:
        if not (0 <= ix < W and 0 <= iy < H):
            return math.inf
        if data[iy, ix] >= 50:
            return t * res
        if tx < ty:
            t, tx, ix = tx, tx + tdx, ix + sx
        else:
            t, ty, iy = ty, ty + tdy, iy + sy
    return math.inf


def test_wall_at_known_distance():
    g = room()                                   # inner east wall face at x = 3.9
    rc = GridRayCaster(g)
    r = rc.cast(1.0, 1.5, 0.0, 1.0, 1, 5.6)[0]
    assert abs(r - 2.9) < RES
    # Oblique beam: the inner south wall face is at y = 0.1.
    a = -math.radians(60)
    r = rc.cast(2.0, 1.5, a, 1.0, 1, 5.6)[0]
    assert abs(r - 1.4 / math.sin(math.radians(60))) < RES


def test_no_hit_within_range_is_inf():
    rc = GridRayCaster(room(w=12.0))
    r = rc.cast(1.0, 1.5, 0.0, 1.0, 1, 5.6)[0]   # wall 10.9 m away
    assert r == math.inf


def test_beam_leaving_the_map_sees_nothing():
    d = np.zeros((50, 50), np.int8)              # no walls at all
    rc = GridRayCaster(Grid(d, RES, (0.0, 0.0, 0.0)))
    r = rc.cast(0.5, 0.5, 0.0, math.pi / 4, 8, 5.0)
    assert np.all(np.isinf(r))


def test_matches_reference_traversal_exactly():
    rng = np.random.default_rng(3)
    boxes = []
    for _ in range(12):
        x0, y0 = rng.uniform(0.2, 5.0), rng.uniform(0.2, 3.0)
        boxes.append((x0, y0, x0 + rng.uniform(0.04, 0.6), y0 + rng.uniform(0.04, 0.6)))
    g = room(6.0, 4.0, boxes)
    rc = GridRayCaster(g)
    n, inc = 683, math.radians(240) / 682
    checked = 0
    for _ in range(8):
        while True:
            x, y = rng.uniform(0.3, 5.7), rng.uniform(0.3, 3.7)
            if rc.circle_free(x, y, 0.15):
                break
        th = rng.uniform(-math.pi, math.pi)
        a0 = th - math.radians(120)
        got = rc.cast(x, y, a0, inc, n, 5.6)
        want = np.array([dda_reference(g.data, RES, x, y, a0 + i * inc, 5.6) for i in range(n)])
        assert np.array_equal(np.isinf(got), np.isinf(want))
        fin = np.isfinite(want)
        assert np.max(np.abs(got[fin] - want[fin])) < 1e-6
        checked += fin.sum()
    assert checked > 1000


def test_full_circle_scan_wraps_around():
    g = room(3.0, 3.0)
    rc = GridRayCaster(g)
    n = 360
    r = rc.cast(1.5, 1.5, -math.pi, 2 * math.pi / n, n, 5.0)
    assert np.all(np.isfinite(r))
    # Distance to a square's wall at each bearing: 1.4 / max(|cos|, |sin|).
    a = -math.pi + 2 * math.pi / n * np.arange(n)
    want = 1.4 / np.maximum(np.abs(np.cos(a)), np.abs(np.sin(a)))
    assert np.max(np.abs(r - want)) < 1e-6


def test_ray_circle_analytic():
    r = ray_circles(0.0, 0.0, [0.0, math.pi / 2], [(2.0, 0.0)], [0.2])
    assert r[0] == pytest.approx(1.8)
    assert r[1] == math.inf
    # Tangent-ish beam: offset 0.1 from the centre line -> t = sqrt(d^2 - 0.01) - ...
    a = math.atan2(0.1, 2.0)
    t = ray_circles(0.0, 0.0, [a], [(2.0, 0.0)], [0.2])[0]
    b = 2.0 * math.cos(a)
    assert t == pytest.approx(b - math.sqrt(b * b - (4.0 - 0.04)))
    # Origin inside the circle (own body): ignored.
    assert ray_circles(0.0, 0.0, [0.0], [(0.05, 0.0)], [0.2])[0] == math.inf


def test_ray_circles_uniform_equals_general():
    rng = np.random.default_rng(1)
    for _ in range(300):
        c = rng.uniform(-3, 3, (2, 2))
        rad = rng.uniform(0.05, 0.5, 2)
        a0, n, inc = rng.uniform(-4, 4), int(rng.integers(1, 700)), rng.uniform(0.001, 0.02)
        want = ray_circles(0.0, 0.0, a0 + inc * np.arange(n), c, rad)
        assert np.array_equal(ray_circles_uniform(0.0, 0.0, a0, inc, n, c, rad), want)


def _two_robot_world(grid, b_xy, laser=None):
    doc = {"robots": [
        {"prefix": "a", "start": {"x": 0.6, "y": 1.5, "theta": 0.0}, "radius": 0.2,
         "laser": dict({"noise_std": 0.0}, **(laser or {}))},
        {"prefix": "b", "start": {"x": b_xy[0], "y": b_xy[1], "theta_deg": 180}, "radius": 0.2,
         "laser": {"noise_std": 0.0}},
    ]}
    return parse_world(doc, path="mem.world.yaml", grid=grid)


def test_teammate_circle_seen_at_known_distance():
    sim = Simulator(_two_robot_world(room(), (2.6, 1.5)), seed=0)
    s = sim.scan("a")
    centre = int(round((0.0 - s.angle_min) / s.angle_increment))
    assert s.ranges[centre] == pytest.approx(2.0 - 0.2, abs=1e-5)
    # And b sees a at the same distance.
    s = sim.scan("b")
    centre = int(round((0.0 - s.angle_min) / s.angle_increment))
    assert s.ranges[centre] == pytest.approx(1.8, abs=1e-5)


def test_teammate_hidden_behind_wall_not_seen():
    g = room(boxes=[(1.5, 1.0, 1.6, 2.0)])        # thin wall between the robots
    sim = Simulator(_two_robot_world(g, (2.6, 1.5)), seed=0)
    s = sim.scan("a")
    centre = int(round((0.0 - s.angle_min) / s.angle_increment))
    assert s.ranges[centre] == pytest.approx(0.9, abs=RES)    # the wall face at x = 1.5
    lx, ly, lth = sim.laser_pose("a")
    ang = lth + s.angle_min + s.angle_increment * np.arange(len(s.ranges))
    circ = ray_circles(lx, ly, ang, [sim.true_pose("b")[:2]], [0.2])
    assert not np.any(np.isclose(s.true_ranges, circ))


def test_rep117_min_and_max_range():
    # b right in front of a: 0.45 m centre distance -> 0.25 m to its body.
    sim = Simulator(_two_robot_world(room(), (1.05, 1.5), laser={"range_min": 0.3, "range_max": 2.0}), seed=0)
    s = sim.scan("a")
    centre = int(round((0.0 - s.angle_min) / s.angle_increment))
    assert s.ranges[centre] == -math.inf                       # closer than range_min
    assert s.ranges.dtype == np.float32
    up = int(round((math.pi / 2 - s.angle_min) / s.angle_increment))
    assert 1.39 < s.ranges[up] < 1.41                           # north wall face at y = 2.9
    # Beams to the far east wall (3.3 m) are beyond range_max=2.0 -> +inf.
    sim2 = Simulator(_two_robot_world(room(), (2.9, 2.5), laser={"range_max": 2.0}), seed=0)
    s2 = sim2.scan("a")
    assert s2.ranges[centre] == math.inf


def test_range_noise_statistics():
    doc = {"robots": [{"prefix": "a", "start": {"x": 1.0, "y": 1.5, "theta": 0.0},
                       "laser": {"noise_std": 0.01, "beams": 3, "fov_deg": 2}}]}
    sim = Simulator(parse_world(doc, path="mem", grid=room()), seed=4)
    r = np.array([sim.scan("a").ranges[1] for _ in range(3000)], dtype=float)
    assert abs(r.mean() - 2.9) < 0.001
    assert 0.009 < r.std() < 0.011


def test_walls_between_counts_obstacles_on_the_segment():
    g = room(6.0, 3.0, boxes=[(2.0, 0.0, 2.2, 3.0), (4.0, 1.0, 4.1, 2.0)])
    rc = GridRayCaster(g)
    assert rc.walls_between(1.0, 1.5, 1.8, 1.5) == 0 and rc.line_of_sight(1.0, 1.5, 1.8, 1.5)
    assert rc.walls_between(1.0, 1.5, 3.0, 1.5) == 1
    assert rc.walls_between(1.0, 1.5, 5.0, 1.5) == 2
    assert rc.walls_between(5.0, 1.5, 1.0, 1.5) == 2          # symmetric
    assert rc.walls_between(3.0, 0.5, 5.0, 0.5) == 0          # passes under the small wall
    assert rc.walls_between(1.0, 1.5, 1.0, 1.5) == 0


try:
    from hypothesis import given, settings, strategies as st
except ImportError:  # pragma: no cover
    given = None

if given is not None:
    @settings(max_examples=40, deadline=None)
    @given(seed=st.integers(0, 2**31 - 1), fov=st.sampled_from([0.5, 3.0, 2 * math.pi]),
           n=st.integers(1, 200), rmax=st.floats(0.1, 3.0))
    def test_property_cast_equals_reference(seed, fov, n, rmax):
        rng = np.random.default_rng(seed)
        d = np.where(rng.random((40, 50)) < 0.08, 100, 0).astype(np.int8)
        d[rng.random((40, 50)) < 0.05] = -1                       # unknown cells are transparent
        g = Grid(d, 0.05, (rng.uniform(-1, 1), rng.uniform(-1, 1), 0.0))
        rc = GridRayCaster(g)
        free = np.argwhere(d < 50)
        r, c = free[rng.integers(len(free))]
        x = g.origin[0] + (c + rng.random()) * 0.05
        y = g.origin[1] + (r + rng.random()) * 0.05
        inc = fov / max(n - 1, 1) if fov < 2 * math.pi else fov / n
        a0 = rng.uniform(-math.pi, math.pi)
        got = rc.cast(x, y, a0, inc, n, rmax)
        want = np.array([dda_reference(d, 0.05, x - g.origin[0], y - g.origin[1], a0 + i * inc, rmax)
                         for i in range(n)])
        assert np.array_equal(np.isinf(got), np.isinf(want))
        fin = np.isfinite(want)
        assert np.allclose(got[fin], want[fin], atol=1e-7)
