"""Mutual detection filter geometry (ROS-free): remove the beams of a laser
scan that hit a teammate's body (seed section 3.6).

A teammate is a circle (x, y, radius) in the own map frame; a beam is
invalidated (NaN, REP 117) if its ray meets the circle enlarged by
``margin`` and the measured range reaches at least the circle's near
intersection, i.e. the beam ended on or behind the teammate's body. A
teammate behind a wall (measured range shorter than the circle's distance)
does not remove the beam. A laser inside a teammate's circle means the
poses are inconsistent; that teammate is ignored rather than blanking the
whole scan.
"""

import numpy as np


def mask_scan(ranges, angle_min, angle_increment, laser_pose, teammates, margin=0.0, range_tol=0.0):
    """A copy of ``ranges`` with every beam that hits a teammate set to NaN.

    Args:
        ranges: sequence of float ranges [m] (NaN / inf allowed, kept as is
            unless masked; +inf, "no return", is masked if its ray crosses a
            teammate).
        angle_min, angle_increment: beam angles in the laser frame [rad].
        laser_pose: (x, y, yaw) of the laser in the map frame.
        teammates: iterable of (x, y, radius) in the map frame [m].
        margin: added to every radius [m].
        range_tol: a beam ending up to this much before the near intersection
            still counts as hitting the teammate [m].
    Returns:
        numpy float array (a copy; unchanged with no teammates).
    """
    out = np.array(ranges, dtype=np.float64, copy=True)
    mates = [tuple(map(float, t)) for t in teammates]
    if not mates or out.size == 0:
        return out
    lx, ly, lyaw = (float(v) for v in laser_pose)
    ang = lyaw + angle_min + angle_increment * np.arange(out.size)
    dx, dy = np.cos(ang), np.sin(ang)
    hit = np.zeros(out.size, bool)
    for tx, ty, rad in mates:
        r = rad + margin
        wx, wy = tx - lx, ty - ly
        d2 = wx * wx + wy * wy
        if r <= 0 or d2 <= r * r:
            continue  # laser inside the circle: inconsistent poses, ignore this teammate
        t = dx * wx + dy * wy                  # along-beam distance of the closest approach
        perp2 = d2 - t * t                     # squared distance of the centre from the ray
        disc = r * r - perp2
        meets = (t > 0) & (disc >= -1e-12)     # tangent beams count as hits
        near = t - np.sqrt(np.maximum(disc, 0.0))
        with np.errstate(invalid="ignore"):
            hit |= meets & (out >= near - range_tol)
    out[hit] = np.nan
    return out
