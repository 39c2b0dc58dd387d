"""CARMEN log reading (FLASER, ROBOTLASER1, ODOM; plain, .gz or .bz2), without ROS.

The same interpretation as the C++ reader (src/core/carmen_log.cpp): FLASER
beams span 180 deg from -90 deg (180/181 beams: 1 deg, 360/361: 0.5 deg,
540/541: 1/3 deg, otherwise pi/(n-1)); the pose fields are the laser's pose
and the robot's odometry pose. Malformed lines of a known type are counted,
other types skipped.
"""

import bz2
import gzip
import math
from dataclasses import dataclass


@dataclass
class LaserRecord:
    stamp: float
    angle_min: float
    angle_increment: float
    range_max: float              # 0 if the log does not say (FLASER)
    ranges: list
    laser_pose: tuple             # (x, y, theta) in the log's odometry frame
    odom: tuple                   # robot (x, y, theta)
    tag: str = "FLASER"


@dataclass
class OdomRecord:
    stamp: float
    odom: tuple
    tv: float = 0.0
    rv: float = 0.0


def open_log(path):
    with open(path, "rb") as f:
        magic = f.read(3)
    if magic[:2] == b"\x1f\x8b":
        return gzip.open(path, "rt", errors="replace")
    if magic == b"BZh":
        return bz2.open(path, "rt", errors="replace")
    return open(path, "r", errors="replace")


def flaser_geometry(n):
    if n in (180, 181):
        inc = math.pi / 180
    elif n in (360, 361):
        inc = math.pi / 360
    elif n in (540, 541):
        inc = math.pi / 540
    else:
        inc = math.pi / (n - 1) if n > 1 else 0.0
    return -math.pi / 2, inc


def parse_line(line):
    """A LaserRecord or OdomRecord, None for other types; ValueError for malformed known lines."""
    tok = line.split()
    if not tok:
        return None
    kind = tok[0]
    try:
        if kind == "ODOM":
            v = [float(t) for t in tok[1:8]]
            if len(v) < 7:
                raise ValueError("short ODOM line")
            return OdomRecord(v[6], (v[0], v[1], v[2]), v[3], v[4])
        if kind == "FLASER":
            n = int(float(tok[1]))
            if not 0 <= n <= 100000 or len(tok) < 2 + n + 7:
                raise ValueError("short FLASER line")
            v = [float(t) for t in tok[2:2 + n + 7]]
            a0, inc = flaser_geometry(n)
            return LaserRecord(v[n + 6], a0, inc, 0.0, v[:n], tuple(v[n:n + 3]), tuple(v[n + 3:n + 6]))
        if kind == "ROBOTLASER1":
            h = [float(t) for t in tok[1:9]]
            n = int(h[7])
            if not 0 <= n <= 100000 or len(tok) < 9 + n + 1:
                raise ValueError("short ROBOTLASER1 line")
            ranges = [float(t) for t in tok[9:9 + n]]
            nr = int(float(tok[9 + n]))
            base = 9 + n + 1 + nr
            if nr < 0 or len(tok) < base + 12:
                raise ValueError("short ROBOTLASER1 line")
            v = [float(t) for t in tok[base:base + 12]]
            return LaserRecord(v[11], h[1], h[3], h[4], ranges, tuple(v[0:3]), tuple(v[3:6]),
                               "ROBOTLASER1")
    except (IndexError, ValueError) as e:
        raise ValueError("malformed %s line: %s" % (kind, e)) from e
    return None


def read_log(path):
    """(records in file order, counts {laser, odom, malformed, skipped, bad_lines}).

    ``bad_lines`` lists the first few malformed lines as (line number, reason).
    """
    out, counts = [], {"laser": 0, "odom": 0, "malformed": 0, "skipped": 0, "bad_lines": []}
    with open_log(path) as f:
        for lineno, line in enumerate(f, 1):
            if not line.strip() or line.startswith("#"):
                continue
            try:
                rec = parse_line(line)
            except ValueError as e:
                counts["malformed"] += 1
                if len(counts["bad_lines"]) < 3:
                    counts["bad_lines"].append((lineno, str(e)))
                continue
            if rec is None:
                counts["skipped"] += 1
            else:
                counts["laser" if isinstance(rec, LaserRecord) else "odom"] += 1
                out.append(rec)
    return out, counts




def scan_key(ranges):
    """A scan's identity across logs: its ranges as printed (centimetres)."""
    return tuple(int(round(100.0 * r)) for r in ranges)


def match_scans(lasers, reference):
    """Pair the scans of a reference log (e.g. a Freiburg *corrected* log) with a raw log's.

    The corrected logs hold a subset of the raw log's scans, with the same ranges but
    other timestamps (relative or printed with too few digits) and SLAM-corrected poses.
    Returns ``{index into lasers: reference LaserRecord}``: each reference scan, in order,
    goes to the first raw scan after the previous match with exactly the same ranges;
    reference scans without such a raw scan are left out.
    """
    where = {}
    for i, r in enumerate(lasers):
        where.setdefault(scan_key(r.ranges), []).append(i)
    out, last = {}, -1
    for ref in reference:
        cands = where.get(scan_key(ref.ranges), ())
        j = next((i for i in cands if i > last), None)
        if j is not None:
            out[j] = ref
            last = j
    return out
