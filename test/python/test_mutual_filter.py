"""Mutual detection filter geometry."""

import math

import numpy as np

from mrslam.mutual_filter import mask_scan

N = 361
AMIN, AINC = -math.pi / 2, math.pi / 360  # 180 deg, 0.5 deg


def beam_angle(i):
    return AMIN + i * AINC


def test_no_teammates_is_identity():
    r = np.linspace(0.5, 8.0, N)
    r[10] = np.inf
    r[20] = np.nan
    out = mask_scan(r, AMIN, AINC, (1.0, 2.0, 0.3), [])
    assert out is not r
    np.testing.assert_array_equal(out, r)


def test_teammate_in_front_removes_beams_on_its_body():
    r = np.full(N, 10.0)                     # wall 10 m away everywhere
    # teammate 3 m straight ahead (beam 180 = 0 rad), radius 0.3: its body returns ~2.7 m
    for i in range(N):
        a = beam_angle(i)
        if abs(3.0 * math.sin(a)) <= 0.3 and math.cos(a) > 0:
            r[i] = 3.0 * math.cos(a) - math.sqrt(0.09 - (3.0 * math.sin(a)) ** 2)
    out = mask_scan(r, AMIN, AINC, (0.0, 0.0, 0.0), [(3.0, 0.0, 0.3)], margin=0.05)
    masked = np.nonzero(np.isnan(out))[0]
    assert 180 in masked
    half = math.degrees(math.asin(0.35 / 3.0))
    assert len(masked) == 2 * int(half / 0.5) + 1
    keep = np.ones(N, bool)
    keep[masked] = False
    np.testing.assert_array_equal(out[keep], r[keep])


def test_beam_tangent_to_circle_counts_as_hit():
    # one beam at 0 rad; teammate centre at (2, 0.5), radius 0.5: the beam grazes it at (2, 0)
    out = mask_scan([5.0], 0.0, 0.0, (0.0, 0.0, 0.0), [(2.0, 0.5, 0.5)])
    assert np.isnan(out[0])
    out = mask_scan([5.0], 0.0, 0.0, (0.0, 0.0, 0.0), [(2.0, 0.5001, 0.5)])
    assert out[0] == 5.0
    out = mask_scan([1.9], 0.0, 0.0, (0.0, 0.0, 0.0), [(2.0, 0.5, 0.5)])
    assert out[0] == 1.9  # ends before the tangent point


def test_teammate_behind_a_wall_keeps_the_beam():
    # wall at 2 m, teammate at 4 m behind it
    r = np.full(N, 2.0)
    out = mask_scan(r, AMIN, AINC, (0.0, 0.0, 0.0), [(4.0, 0.0, 0.3)], margin=0.1)
    np.testing.assert_array_equal(out, r)


def test_teammate_behind_the_laser_is_ignored():
    r = np.full(N, 5.0)   # beams cover the front half only
    out = mask_scan(r, AMIN, AINC, (0.0, 0.0, 0.0), [(-2.0, 0.0, 0.3)])
    np.testing.assert_array_equal(out, r)


def test_laser_pose_is_applied():
    # laser at (1, 1) facing +y; teammate at (1, 4): straight ahead
    r = np.full(N, 10.0)
    out = mask_scan(r, AMIN, AINC, (1.0, 1.0, math.pi / 2), [(1.0, 4.0, 0.3)])
    assert np.isnan(out[180]) and not np.isnan(out[0]) and not np.isnan(out[360])


def test_several_teammates():
    r = np.full(N, 10.0)
    mates = [(3.0, 0.0, 0.3), (0.0, 3.0, 0.3), (0.0, -3.0, 0.3), (20.0, 0.0, 0.3)]
    out = mask_scan(r, AMIN, AINC, (0.0, 0.0, 0.0), mates)
    nan = np.isnan(out)
    assert nan[180] and nan[360] and nan[0]   # ahead, left (+90 deg), right (-90 deg)
    assert not nan[90] and not nan[270]
    # the teammate 20 m away is beyond the 10 m wall: it adds nothing
    out2 = mask_scan(r, AMIN, AINC, (0.0, 0.0, 0.0), mates[:3])
    np.testing.assert_array_equal(np.isnan(out2), nan)


def test_max_range_beam_through_teammate_is_masked_nan_stays():
    r = np.full(N, np.inf)
    r[0] = np.nan
    out = mask_scan(r, AMIN, AINC, (0.0, 0.0, 0.0), [(3.0, 0.0, 0.3)])
    assert np.isnan(out[180]) and np.isnan(out[0]) and np.isinf(out[90])


def test_laser_inside_circle_ignores_that_teammate():
    r = np.full(N, 3.0)
    out = mask_scan(r, AMIN, AINC, (0.0, 0.0, 0.0), [(0.1, 0.0, 0.3)])
    np.testing.assert_array_equal(out, r)


def _reference(ranges, amin, ainc, pose, mates, margin):
    """Per-beam scalar version of the rule, for comparison."""
    out = list(ranges)
    lx, ly, lyaw = pose
    for i, rng_ in enumerate(ranges):
        a = lyaw + amin + i * ainc
        dx, dy = math.cos(a), math.sin(a)
        for tx, ty, rad in mates:
            r = rad + margin
            wx, wy = tx - lx, ty - ly
            if wx * wx + wy * wy <= r * r:
                continue
            t = dx * wx + dy * wy
            disc = r * r - (wx * wx + wy * wy - t * t)
            if t > 0 and disc >= 0 and not math.isnan(rng_) and rng_ >= t - math.sqrt(disc):
                out[i] = float("nan")
    return np.array(out)


def test_matches_scalar_reference_on_random_scenes():
    rng = np.random.default_rng(0)
    for _ in range(30):
        n = int(rng.integers(10, 400))
        ranges = rng.uniform(0.1, 12.0, n)
        ranges[rng.random(n) < 0.05] = np.inf
        ranges[rng.random(n) < 0.05] = np.nan
        mates = [(rng.uniform(-6, 6), rng.uniform(-6, 6), rng.uniform(0.1, 0.6)) for _ in range(rng.integers(0, 4))]
        pose = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3))
        amin, ainc = -rng.uniform(0.5, 3.1), rng.uniform(0.002, 0.02)
        got = mask_scan(ranges, amin, ainc, pose, mates, margin=0.1)
        want = _reference(ranges, amin, ainc, pose, mates, 0.1)
        np.testing.assert_array_equal(np.isnan(got), np.isnan(want))
        keep = ~np.isnan(got)
        np.testing.assert_array_equal(got[keep], ranges[keep])
