"""Relative-motion error of a SLAM trajectory (Kuemmerle et al. 2009), without ROS.

"On measuring the accuracy of SLAM algorithms" (Autonomous Robots 27:397-407)
scores a trajectory by comparing, for every ground-truth relation
``delta*_ij`` between the poses at times ``t1`` and ``t2``, the estimated
relative motion ``delta_ij = x_i^-1 (+) x_j`` with it. The error of one
relation is ``e = delta*_ij^-1 (+) delta_ij``; its translational part is
``|(e.x, e.y)|`` [m] and its rotational part ``|normalize(e.theta)|`` (reported in degrees).

Files:
  trajectory: ``timestamp x y theta`` per line (slam_offline's trajectory.txt).
  relations:  ``t1 t2 x y z roll pitch yaw`` per line (the benchmark's
              ``*.relations``); only x, y and yaw are used (2D).

Timestamps of a relation are matched to the nearest trajectory pose; a
relation whose t1 or t2 has no pose within ``tolerance`` seconds is skipped
and counted in ``n_skipped``.
"""

import argparse
import bisect
import json
import logging
import math
import sys

logger = logging.getLogger(__name__)


def normalize_angle(a):
    """Wraps an angle [rad] to (-pi, pi]."""
    a = math.fmod(a, 2.0 * math.pi)
    if a <= -math.pi:
        a += 2.0 * math.pi
    elif a > math.pi:
        a -= 2.0 * math.pi
    return a


def compose(a, b):
    """Pose composition a (+) b of (x, y, theta) tuples."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1],
            normalize_angle(a[2] + b[2]))


def inverse(a):
    """Inverse of pose a."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], normalize_angle(-a[2]))


def relative(a, b):
    """Relative pose a^-1 (+) b: b seen from a."""
    return compose(inverse(a), b)


def _rows(path, min_cols):
    with open(path) as f:
        for lineno, line in enumerate(f, 1):
            line = line.split('#', 1)[0].strip()
            if not line:
                continue
            parts = line.split()
            if len(parts) < min_cols:
                raise ValueError('%s:%d: expected at least %d columns, got %d'
                                 % (path, lineno, min_cols, len(parts)))
            try:
                yield [float(p) for p in parts[:min_cols]]
            except ValueError:
                raise ValueError('%s:%d: not a number in %r' % (path, lineno, line))


def load_trajectory(path, sort=True):
    """Reads ``timestamp x y theta`` lines.

    Returns:
        list of (t, (x, y, theta)) sorted by t (in the file's order with ``sort=False``:
        slam_offline writes one line per scan of the log, in the log's order).
    """
    traj = [(r[0], (r[1], r[2], r[3])) for r in _rows(path, 4)]
    if sort:
        traj.sort(key=lambda p: p[0])
    return traj


def load_relations(path):
    """Reads ``t1 t2 x y z roll pitch yaw`` lines.

    Returns:
        list of (t1, t2, (x, y, yaw)).
    """
    return [(r[0], r[1], (r[2], r[3], r[7])) for r in _rows(path, 8)]


class _Index(object):
    def __init__(self, traj):
        self.times = [t for t, _ in traj]
        self.poses = [p for _, p in traj]

    def nearest(self, t, tolerance):
        i = bisect.bisect_left(self.times, t)
        best = None
        for j in (i - 1, i):
            if 0 <= j < len(self.times):
                d = abs(self.times[j] - t)
                if d <= tolerance and (best is None or d < best[0]):
                    best = (d, j)
        return None if best is None else self.poses[best[1]]


def _stats(values):
    n = len(values)
    if n == 0:
        return {'mean': None, 'std': None, 'max': None}
    mean = sum(values) / n
    var = sum((v - mean) ** 2 for v in values) / n
    return {'mean': mean, 'std': math.sqrt(var), 'max': max(values)}


def matched_relations(traj, relations, tolerance=0.01):
    """The relations that have a pose at both ends, with those poses and their errors.

    Returns:
        (rows, n_skipped) with rows a list of (p1, p2, trans [m], rot [rad]): the trajectory's
        poses nearest t1 and t2 and the relation's error, in the relations' order.
    """
    index = _Index(traj)
    rows = []
    skipped = 0
    for t1, t2, gt in relations:
        p1 = index.nearest(t1, tolerance)
        p2 = index.nearest(t2, tolerance)
        if p1 is None or p2 is None:
            skipped += 1
            continue
        e = compose(inverse(gt), relative(p1, p2))
        rows.append((p1, p2, math.hypot(e[0], e[1]), abs(normalize_angle(e[2]))))
    return rows, skipped


def relation_errors(traj, relations, tolerance=0.01):
    """Per-relation errors.

    Args:
        traj: output of load_trajectory.
        relations: output of load_relations.
        tolerance: max |t_relation - t_pose| [s] for a timestamp match.

    Returns:
        (errors, n_skipped) with errors a list of (trans [m], rot [rad]).
    """
    rows, skipped = matched_relations(traj, relations, tolerance)
    return [(r[2], r[3]) for r in rows], skipped


def evaluate(traj, relations, tolerance=0.01):
    """Kuemmerle et al. 2009 metric summary.

    Returns:
        dict with n, n_skipped, trans {mean, std, max} [m], rot {mean, std,
        max} [deg], trans_sq_mean [m^2], rot_sq_mean [deg^2]. std is the
        population standard deviation.
    """
    errors, skipped = relation_errors(traj, relations, tolerance)
    trans = [e[0] for e in errors]
    rot = [math.degrees(e[1]) for e in errors]
    n = len(errors)
    return {
        'n': n,
        'n_skipped': skipped,
        'trans': _stats(trans),
        'rot': _stats(rot),
        'trans_sq_mean': sum(t * t for t in trans) / n if n else None,
        'rot_sq_mean': sum(r * r for r in rot) / n if n else None,
    }


#: units of the fields of evaluate()'s summary, also printed by the command line as ``units``
UNITS = {'trans': 'm', 'rot': 'deg', 'trans_sq_mean': 'm^2', 'rot_sq_mean': 'deg^2'}

OUTPUT_FIELDS = """\
printed fields (JSON):
  n               relations scored (a pose within --tolerance of both t1 and t2)
  n_skipped       relations without such poses (not scored; warned about on stderr)
  trans           translational error |(e.x, e.y)| per relation [m]:
                  {mean, std (population), max}
  rot             rotational error |e.theta| per relation [deg] (degrees, not radians):
                  {mean, std (population), max}
  trans_sq_mean   mean of the squared translational errors [m^2]
  rot_sq_mean     mean of the squared rotational errors [deg^2]
  units           these units: {"trans": "m", "rot": "deg", "trans_sq_mean": "m^2",
                  "rot_sq_mean": "deg^2"}
With no relation scored the statistics are null and the exit status is 1; unreadable
or malformed files exit with 2."""


def main(argv=None):
    """Command line: evaluate_relations TRAJECTORY RELATIONS [--tolerance S]."""
    parser = argparse.ArgumentParser(
        prog='evaluate_relations',
        description='Relative-motion error (Kuemmerle et al. 2009) of a trajectory against a\n'
                    'relations file, printed as JSON: translation in metres, rotation in degrees.',
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=OUTPUT_FIELDS)
    parser.add_argument('trajectory', help='timestamp x y theta per line')
    parser.add_argument('relations', help='t1 t2 x y z roll pitch yaw per line')
    parser.add_argument('--tolerance', type=float, default=0.01,
                        help='timestamp match tolerance [s] (default 0.01)')
    args = parser.parse_args(argv)
    try:
        result = evaluate(load_trajectory(args.trajectory),
                          load_relations(args.relations), args.tolerance)
    except (IOError, OSError, ValueError) as e:
        sys.stderr.write('evaluate_relations: %s\n' % e)
        return 2
    if result['n_skipped']:
        logger.warning('%d relations had no pose within %.3f s',
                       result['n_skipped'], args.tolerance)
    result['units'] = dict(UNITS)
    print(json.dumps(result, indent=2))
    return 0 if result['n'] else 1
