"""Planar rigid transforms (x [m], y [m], theta [rad]) as plain tuples."""

import math


def compose(a, b):
    """a ⊕ b: pose b, given in frame a, expressed in a's parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1],
            math.atan2(math.sin(a[2] + b[2]), math.cos(a[2] + b[2])))


def inverse(a):
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


def between(a, b):
    """Pose b expressed in frame a (a^-1 ⊕ b)."""
    return compose(inverse(a), b)
