"""carmen_to_bag: convert a CARMEN log into ROS 1 bags (written with the rosbags library).

    rosrun mrslam carmen_to_bag LOG OUT.bag [--prefix NAME[,NAME,...]]
        [--split N [--first-scan K --scans M] | --segments K:N,K:N] [--tf-gap START SECONDS]
        [--truth CORRECTED_LOG [--relations FILE]] [--compress bz2|lz4] [--quiet]

Each bag has, for robot prefix P: ``/P/base_scan`` (sensor_msgs/LaserScan,
frame ``P/base_laser_link``), ``/P/odom`` (nav_msgs/Odometry ``P/odom`` ->
``P/base_link``), ``/tf`` (the same odometry) and ``/tf_static`` (the laser
mounting, from the first FLASER/ROBOTLASER1 line's laser and robot poses).
Odometry is written at every laser line (its embedded odometry, so tf exists
at every scan stamp) and at every ODOM line.

Ranges are written as logged; ``range_max`` is set just below the log's
largest reading (CARMEN's "no return" value, e.g. 81.91 or 50.0), so those
readings are beyond range_max, i.e. invalid per REP 117, and a SLAM node
ignores them exactly as slam_gmapping and ``slam_offline`` do.

``--first-scan K --scans M`` convert only laser scans K..K+M-1 (and the lines
between them). ``--segments K1:N1,K2:N2,...`` instead makes one robot of each
given piece (N scans from scan K), e.g. two passes of the robot through the same
rooms minutes apart: a team whose maps overlap much more than consecutive pieces.

``--split N`` cuts the selection into N consecutive segments of (about) equal
numbers of scans, written as ``OUT_robot_0.bag`` ... with prefixes robot_0 ...
(``--prefix alpha,bravo,...`` names them instead: one ROS name per piece of
``--split`` or ``--segments``, in order, used for the bag names ``OUT_alpha.bag``,
the topics, the frames and the truth file's keys; a count that does not match the
number of pieces, a single name included, is an error);
every segment gets its own odometry origin (its first pose is the origin, so the
robots' relative initial poses are unknown to them) and its time is shifted so
that all segments start together at the selection's start time (play them at
once with ``rosbag play --clock``, e.g. ``launch/team_bag.launch``).

``OUT.truth.yaml`` gives, for every pair ``a->b``, the pose of b's odom frame in
a's odom frame, i.e. ``between(P_a, P_b)`` of the true robot poses at the two
segments' first scans (a SLAM map frame starts at the odom frame, so this is also
b's map frame in a's map frame). The true poses come from ``--truth
CORRECTED_LOG``: the Freiburg corrected logs hold a subset of the raw logs' scans
(same ranges, other timestamps) with SLAM-corrected poses; each corrected scan is
matched to the raw scan with the same ranges, and the segment cuts move to the
nearest matched scan. A relations file (Kuemmerle et al. 2009) is not used as
the source: its relations join nearby timestamps (mean 0.5 m apart), and chaining
tens of them between two segment starts would add up their errors; with
``--relations`` the truth poses are instead scored against it (``truth_check``:
the error of the relations that join two matched scans of the whole log; e.g.
Intel: 97 relations, 0.036 m and 0.56 deg mean). Without ``--truth`` the
log's own poses are used (ground truth only for a corrected log; raw odometry
otherwise), which ``pose_source`` says.

With ``--truth`` the truth file is written without ``--split`` too, and every
segment lists ``true_poses``: ``[bag time, x, y, theta]`` of its matched scans in
its odom frame, to score a SLAM trajectory or map against.

``--tf-gap START SECONDS`` leaves the odometry (``/odom`` and ``/tf``) out for
SECONDS from START s after each segment's start: a fault for robustness tests.

Bad input (missing file, no scans, a truth log without common scans) is one
clear error line and exit status 2; malformed lines are counted, reported with
their line numbers and skipped.
"""

import argparse
import bisect
import math
import os
import sys

import numpy as np
import yaml

from mrslam import relations
from mrslam.carmen import LaserRecord, OdomRecord, match_scans, read_log
from mrslam.geometry import between as _between, compose as _compose, inverse as _inverse
from mrslam.team import _NAME_RE as _ROBOT_NAME_RE   # the robot table's rule for a robot prefix

TF_MSG = "geometry_msgs/TransformStamped[] transforms\n"


class Progress:
    def __init__(self, total, label, stream=None):
        self.total, self.label, self.last = max(1, total), label, -1
        self.stream = stream or sys.stderr

    def update(self, n):
        pct = int(100 * n / self.total)
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4) + "." * (25 - pct // 4)
            self.stream.write("\r%s [%s] %3d%% %d/%d" % (self.label, bar, pct, n, self.total))
            self.stream.flush()

    def done(self):
        self.stream.write("\n")


class BagWriter:
    """One robot's bag: scans, odometry, tf and the static laser mounting."""

    def __init__(self, path, prefix, laser_offset, range_max, compress=None):
        from rosbags.rosbag1 import Writer
        from rosbags.typesys import Stores, get_typestore, get_types_from_msg
        self.ts = get_typestore(Stores.ROS1_NOETIC)
        if "tf2_msgs/msg/TFMessage" not in self.ts.types:
            self.ts.register(get_types_from_msg(TF_MSG, "tf2_msgs/msg/TFMessage"))
        t = self.ts.types
        self.T = t
        self.prefix, self.laser_offset, self.range_max = prefix, laser_offset, range_max
        if os.path.exists(path):
            os.remove(path)
        self.w = Writer(path)
        if compress:
            self.w.set_compression(Writer.CompressionFormat[compress.upper()])
        self.w.open()
        self.c_scan = self.w.add_connection("/%s/base_scan" % prefix, "sensor_msgs/msg/LaserScan",
                                            typestore=self.ts)
        self.c_odom = self.w.add_connection("/%s/odom" % prefix, "nav_msgs/msg/Odometry", typestore=self.ts)
        self.c_tf = self.w.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=self.ts)
        self.c_static = self.w.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=self.ts,
                                              latching=1)
        self.seq = 0
        self.static_written = False

    def _time(self, t):
        sec = int(math.floor(t))
        return self.T["builtin_interfaces/msg/Time"](sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1000000000)

    def _header(self, t, frame):
        self.seq += 1
        return self.T["std_msgs/msg/Header"](seq=self.seq, stamp=self._time(t), frame_id=frame)

    def _tfs(self, t, parent, child, pose):
        T = self.T
        tr = T["geometry_msgs/msg/Transform"](
            translation=T["geometry_msgs/msg/Vector3"](x=pose[0], y=pose[1], z=0.0),
            rotation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(pose[2] / 2),
                                                      w=math.cos(pose[2] / 2)))
        return T["geometry_msgs/msg/TransformStamped"](header=self._header(t, parent), child_frame_id=child,
                                                      transform=tr)

    def _write(self, conn, t, msg):
        self.w.write(conn, int(round(t * 1e9)), self.ts.serialize_ros1(msg, conn.msgtype))

    def static(self, t):
        if self.static_written:
            return
        self.static_written = True
        msg = self.T["tf2_msgs/msg/TFMessage"](transforms=[
            self._tfs(t, self.prefix + "/base_link", self.prefix + "/base_laser_link", self.laser_offset)])
        self._write(self.c_static, t, msg)

    def odom(self, t, pose, tv=0.0, rv=0.0):
        T = self.T
        q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(pose[2] / 2), w=math.cos(pose[2] / 2))
        p = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=pose[0], y=pose[1], z=0.0),
                                        orientation=q)
        tw = T["geometry_msgs/msg/Twist"](linear=T["geometry_msgs/msg/Vector3"](x=tv, y=0.0, z=0.0),
                                          angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=rv))
        msg = T["nav_msgs/msg/Odometry"](
            header=self._header(t, self.prefix + "/odom"), child_frame_id=self.prefix + "/base_link",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=tw, covariance=np.zeros(36)))
        self._write(self.c_odom, t, msg)
        self._write(self.c_tf, t, self.T["tf2_msgs/msg/TFMessage"](
            transforms=[self._tfs(t, self.prefix + "/odom", self.prefix + "/base_link", pose)]))

    def scan(self, t, rec):
        r = np.asarray(rec.ranges, dtype=np.float32)
        n = len(r)
        msg = self.T["sensor_msgs/msg/LaserScan"](
            header=self._header(t, self.prefix + "/base_laser_link"), angle_min=rec.angle_min,
            angle_max=rec.angle_min + rec.angle_increment * max(0, n - 1), angle_increment=rec.angle_increment,
            time_increment=0.0, scan_time=0.0, range_min=0.0, range_max=float(self.range_max),
            ranges=r, intensities=np.zeros(0, np.float32))
        self._write(self.c_scan, t, msg)

    def close(self):
        self.w.close()


def _monotone_times(t):
    """Times in file order made non-decreasing, and how many stamps were kept.

    The longest non-decreasing subsequence keeps its stamps; every other record gets a
    time interpolated between its kept neighbours in file order. Logs like Intel's
    print some stamps up to ~1 s off (every ~15th line, 2 % of them) while the lines
    themselves, and the odometry in them, are in order.
    """
    t = np.asarray(t, float)
    tails, tails_idx, prev = [], [], np.full(len(t), -1)
    for i, v in enumerate(t):
        k = bisect.bisect_right(tails, v)
        if k == len(tails):
            tails.append(v)
            tails_idx.append(i)
        else:
            tails[k], tails_idx[k] = v, i
        prev[i] = tails_idx[k - 1] if k > 0 else -1
    keep, i = [], tails_idx[-1] if tails_idx else -1
    while i >= 0:
        keep.append(i)
        i = prev[i]
    keep.reverse()
    return np.interp(np.arange(len(t)), keep, t[keep]), len(keep)


def _usable_times(records):
    """(records in file order, their times, synthetic?, number of stamps repaired).

    Log timestamps are used when the laser lines' are usable (at most 5 % not
    increasing in file order); stamps out of order are then repaired by
    _monotone_times (sorting by time instead would reorder the odometry and make
    it jump back and forth). Otherwise (all zero, or printed with too few digits)
    laser lines get synthetic times 0.1 s apart and the lines between two of them
    are spread evenly in between, in file order.
    """
    laser_t = np.array([r.stamp for r in records if isinstance(r, LaserRecord)], float)
    if len(laser_t) > 1 and np.mean(np.diff(laser_t) <= 0) <= 0.05:
        times, kept = _monotone_times([r.stamp for r in records])
        return list(records), times, False, len(records) - kept
    times = np.empty(len(records))
    laser_pos = [i for i, r in enumerate(records) if isinstance(r, LaserRecord)]
    anchors = [-1] + laser_pos + [len(records)]
    for k in range(len(anchors) - 1):
        a, b = anchors[k], anchors[k + 1]
        ta, tb = 1.0 + 0.1 * k, 1.0 + 0.1 * (k + 1)
        if a >= 0:
            times[a] = ta
        for j, i in enumerate(range(a + 1, b)):
            times[i] = ta + (tb - ta) * (j + 1) / (b - a)
    return list(records), times, True, 0


class ConvertError(Exception):
    """Bad input for a conversion (reported as one clear line, never a traceback)."""


def _snap(pos, allowed):
    """The entry of the sorted list allowed nearest to pos."""
    j = int(np.searchsorted(allowed, pos))
    cands = [allowed[k] for k in (j - 1, j) if 0 <= k < len(allowed)]
    return min(cands, key=lambda a: abs(a - pos))


def _truth_poses(lasers, truth_log):
    """({laser position: true robot pose} of the raw scans found in truth_log, its scan count)."""
    ref, _ = read_log(truth_log)
    ref = [r for r in ref if isinstance(r, LaserRecord)]
    if not ref:
        raise ConvertError("truth log %s has no FLASER or ROBOTLASER1 line" % truth_log)
    matched = match_scans(lasers, ref)
    if not matched:
        raise ConvertError("truth log %s shares no scan (same ranges) with the log" % truth_log)
    return {i: tuple(r.odom) for i, r in matched.items()}, len(ref)


def _relations_check(relations_path, lasers, truth):
    """The truth poses scored against a relations file (Kuemmerle et al. 2009), raw timestamps.

    Only relations whose both scans have a true pose count (the whole log's: the
    relations rarely join two matched scans of a short selection).
    """
    rels = relations.load_relations(relations_path)
    traj = sorted((lasers[i].stamp, pose) for i, pose in truth.items())
    res = relations.evaluate(traj, rels, tolerance=0.001)
    out = {"relations": os.path.abspath(relations_path), "n": res["n"]}
    if res["n"]:
        out.update({"trans_mean_m": res["trans"]["mean"], "trans_max_m": res["trans"]["max"],
                    "rot_mean_deg": res["rot"]["mean"], "rot_max_deg": res["rot"]["max"]})
    return out


def robot_names(prefix, split=1, segments=None):
    """The prefixes of the robots (pieces) of a conversion: ``split`` pieces, or one per
    ``segments`` (first scan, number of scans) piece; raises ConvertError.

    prefix None: robot_0, robot_1, ... (robot_0 alone without a split); an empty one is an
    error. Otherwise a comma-separated string (or a list) of exactly one distinct ROS name per
    piece, in order (as a robot table's prefix: a letter, then letters, digits or _); a single
    name for several pieces is an error too (give one per piece).
    """
    n = len(segments) if segments else split
    pieces = ("--segments %s" % ",".join("%d:%d" % sg for sg in segments) if segments
              else "--split %d" % split)
    if prefix is None:
        return ["robot_%d" % k for k in range(n)]
    names = [p.strip() for p in prefix.split(",")] if isinstance(prefix, str) else [str(p) for p in prefix]
    if names in ([], [""]):
        raise ConvertError("--prefix: no name given (leave --prefix out for robot_0, robot_1, ...)")
    for p in names:
        if not _ROBOT_NAME_RE.match(p):
            raise ConvertError("--prefix: %r is not a ROS name like robot_0 (a letter, then letters, digits "
                               "or _)" % p)
    dup = sorted({p for p in names if names.count(p) > 1})
    if dup:
        raise ConvertError("--prefix: %s given more than once: every robot needs its own name" % ", ".join(dup))
    if len(names) != n:
        given = "%d name%s (%s)" % (len(names), "" if len(names) == 1 else "s", ",".join(names))
        if n == 1:
            raise ConvertError("--prefix: %s for 1 robot: several names need --split N or --segments with "
                               "as many pieces" % given)
        hint = " (e.g. --prefix %s)" % ",".join("%s_%d" % (names[0], k) for k in range(n)) if len(names) == 1 else ""
        raise ConvertError("--prefix: %s but %s makes %d robots: give %d comma-separated names, one per "
                           "piece%s" % (given, pieces, n, n, hint))
    return names


def convert(log, out, prefix=None, split=1, quiet=False, first_scan=0, scans=0, truth_log=None,
            relations_path=None, compress=None, tf_gap=None, segments=None):
    """Write the bag(s); returns (output paths, counts: the lines read, and ``scans_written`` over
    all bags). Raises ConvertError on bad input.

    prefix: the robots' prefixes, see :func:`robot_names` (None: robot_0, robot_1, ...).

    first_scan/scans select a slice of the log's laser scans (scans 0: to the end).
    truth_log: a log holding (a subset of) the same scans with ground-truth poses (a
    Freiburg corrected log); segment cuts are then moved to the nearest scan it has.
    tf_gap: (start, duration) [s after each segment's start]: no odometry (/odom, /tf)
    is written in that window, a fault for robustness tests.
    segments: [(first scan, number of scans), ...] instead of split/first_scan/scans:
    one robot per given piece of the log (e.g. two passes through the same rooms).
    """
    names = robot_names(prefix, split, segments)
    if not os.path.isfile(log):
        raise ConvertError("no such log %s" % log)
    for path, what in ((truth_log, "truth log"), (relations_path, "relations file")):
        if path and not os.path.isfile(path):
            raise ConvertError("no such %s %s" % (what, path))
    if not quiet:
        print("carmen_to_bag: reading %s" % log, file=sys.stderr)
    records, counts = read_log(log)
    if counts["malformed"]:
        print("carmen_to_bag: %s: %d malformed line(s) skipped, first: %s"
              % (log, counts["malformed"], "; ".join("line %d: %s" % b for b in counts["bad_lines"])),
              file=sys.stderr)
    if not any(isinstance(r, LaserRecord) for r in records):
        raise ConvertError("%s has no FLASER or ROBOTLASER1 line" % log)
    records, times, synthetic, repaired = _usable_times(records)
    if synthetic:
        print("carmen_to_bag: %s: timestamps are not increasing (zero or low precision); "
              "using 10 Hz scan times instead" % log, file=sys.stderr)
    elif repaired:
        print("carmen_to_bag: %s: %d of %d timestamps out of file order; interpolated between their "
              "neighbours" % (log, repaired, len(records)), file=sys.stderr)
    laser_idx = [i for i, r in enumerate(records) if isinstance(r, LaserRecord)]
    lasers = [records[i] for i in laser_idx]
    if segments:
        ranges = [(k, min(len(lasers), k + n)) for k, n in segments]
        for (k, n), (a, b) in zip(segments, ranges):
            if not 0 <= k < len(lasers) or n <= 0:
                raise ConvertError("segment %d:%d: the log has %d scans" % (k, n, len(lasers)))
        split = len(ranges)
    else:
        s0 = first_scan
        s1 = len(lasers) if scans <= 0 else min(len(lasers), first_scan + scans)
        if not 0 <= s0 < len(lasers):
            raise ConvertError("--first-scan %d: the log has %d scans" % (first_scan, len(lasers)))
        cuts = [int(b) for b in np.linspace(s0, s1, split + 1)]
        ranges = list(zip(cuts[:-1], cuts[1:]))
    truth, truth_src = None, None
    if truth_log:
        if not quiet:
            print("carmen_to_bag: matching the scans of %s" % truth_log, file=sys.stderr)
        truth_all, n_ref = _truth_poses(lasers, truth_log)
        n_matched = len(truth_all)
        truth = {i: p for i, p in truth_all.items() if any(a <= i < b for a, b in ranges)}
        allowed = sorted(truth)
        # every segment starts at a scan with a true pose (its odom frame's pose in the world): the
        # nearest one (consecutive segments: the cut moves, the previous segment ends there)
        for a, b in ranges:
            if not any(a <= j < b for j in allowed):
                raise ConvertError("scans %d..%d have no scan of the truth log %s" % (a, b - 1, truth_log))
        if segments:
            ranges = [(_snap(a, [j for j in allowed if a <= j < b]), b) for a, b in ranges]
        else:
            st = [_snap(a, allowed) for a, _ in ranges] + [ranges[-1][1]]
            ranges = list(zip(st[:-1], st[1:]))
        truth_src = ("%s: SLAM-corrected poses of %d of its %d scans matched to this log's scans by their "
                     "ranges" % (os.path.abspath(truth_log), n_matched, n_ref))
    nonempty = [k for k, r in enumerate(lasers) if r.ranges]
    maxval = max(max(lasers[k].ranges) for k in nonempty) if nonempty else 0.0
    robot_max = max((r.range_max for r in lasers), default=0.0)
    range_max = (robot_max if robot_max > 0 else maxval) - 0.01
    if any(a >= b for a, b in ranges):
        raise ConvertError("too few scans%s to cut %d segments" % (" with a true pose" if truth else "", split))
    first = lasers[ranges[0][0]]
    laser_offset = _between(first.odom, first.laser_pose)
    base, ext = os.path.splitext(out)
    outputs = []
    meta = {"log": os.path.abspath(log), "scans": [ranges[0][0], ranges[-1][1]],
            "pose_source": truth_src or ("the log's own poses: ground truth only if LOG is a corrected log, "
                                         "otherwise raw odometry (pass --truth CORRECTED_LOG)"),
            "note": ("the SLAM map frame of a robot starts at its odom frame, so a pair is also the true pose "
                     "of b's map frame in a's map frame before any SLAM correction"),
            "segments": {}, "pairs": {}}
    rec_range = [(laser_idx[a], laser_idx[b] if b < len(lasers) else len(records)) for a, b in ranges]
    n_records = sum(hi - lo for lo, hi in rec_range)
    progress = None if quiet else Progress(n_records, "carmen_to_bag")
    done = 0
    t0 = times[rec_range[0][0]]
    t_base = max(t0, 1.0)          # ROS time 0 means "unset": start at 1 s at the earliest
    starts = {}
    for k in range(split):
        p = names[k]
        lo, hi = rec_range[k]
        path = out if split == 1 else "%s_%s%s" % (base, p, ext or ".bag")
        w = BagWriter(path, p, laser_offset, range_max, compress)
        origin = records[lo].odom
        starts[p] = truth[ranges[k][0]] if truth is not None else origin
        shift = (t_base - times[lo]) if split > 1 else (t_base - t0)
        n_scans = n_dropped = 0
        gap = None if tf_gap is None else (times[lo] + shift + tf_gap[0], times[lo] + shift + sum(tf_gap))
        for i in range(lo, hi):
            r, t = records[i], times[i] + shift
            w.static(t)
            rel = _between(origin, r.odom) if split > 1 else r.odom
            in_gap = gap is not None and gap[0] <= t < gap[1]
            n_dropped += in_gap
            if isinstance(r, OdomRecord):
                if not in_gap:
                    w.odom(t, rel, r.tv, r.rv)
            else:
                if not in_gap:
                    w.odom(t, rel)
                w.scan(t, r)
                n_scans += 1
            done += 1
            if progress and done % 500 == 0:
                progress.update(done)
        w.close()
        outputs.append(path)
        counts["scans_written"] = counts.get("scans_written", 0) + n_scans
        seg = meta["segments"][p] = {"bag": os.path.basename(path), "scans": n_scans,
                                     "first_scan": ranges[k][0], "start_pose_in_log": [float(v) for v in origin],
                                     "true_start_pose": [float(v) for v in starts[p]],
                                     "time_shift_s": float(shift),
                                     "bag_time": [float(times[lo] + shift), float(times[hi - 1] + shift)]}
        if gap is not None:
            seg["tf_gap"] = {"from": float(gap[0]), "to": float(gap[1]), "odometry_messages_dropped": int(n_dropped)}
        if truth is not None:
            # true poses of the matched scans in the robot's odom frame (= its SLAM map frame at the start)
            odom_world = _compose(starts[p], _inverse((0.0, 0.0, 0.0) if split > 1 else origin))
            seg["true_poses"] = [[float(times[laser_idx[j]] + shift)] + [float(v) for v in
                                                                          _between(odom_world, truth[j])]
                                 for j in allowed if ranges[k][0] <= j < ranges[k][1]]
    if progress:
        progress.update(n_records)
        progress.done()
    for a in starts:
        for b in starts:
            if a != b:
                meta["pairs"]["%s->%s" % (a, b)] = [float(v) for v in _between(starts[a], starts[b])]
    if truth is not None and relations_path:
        if synthetic:
            meta["truth_check"] = {"relations": os.path.abspath(relations_path), "n": 0,
                                   "why": "the log's timestamps are unusable"}
        else:
            meta["truth_check"] = _relations_check(relations_path, lasers, truth_all)
    if split > 1 or truth is not None:
        with open(base + ".truth.yaml", "w") as f:
            f.write("# pairs 'a->b': pose [x m, y m, theta rad] of b's odom frame in a's odom frame\n")
            yaml.safe_dump(meta, f, sort_keys=False)
    return outputs, counts


def main(argv=None):
    ap = argparse.ArgumentParser(
        prog="carmen_to_bag",
        description="Convert a CARMEN log (FLASER, ROBOTLASER1, ODOM; plain/.gz/.bz2) into ROS 1 bags.")
    ap.add_argument("log")
    ap.add_argument("out", help="output bag (with --split/--segments: OUT_NAME.bag per robot, by default "
                                "OUT_robot_0.bag ..., and OUT.truth.yaml)")
    ap.add_argument("--prefix", metavar="NAME[,NAME,...]",
                    help="robot prefix of the topics (/NAME/base_scan, /NAME/odom), the frames (NAME/odom, "
                         "NAME/base_link, NAME/base_laser_link), with --split/--segments the bag names "
                         "(OUT_NAME.bag) and the truth file's pairs (a->b): one ROS name per robot, "
                         "comma-separated and in piece order, e.g. --split 2 --prefix alpha,bravo. The count "
                         "must match the pieces: a single name with --split N > 1 is an error (give N names). "
                         "Default: robot_0 (robot_0, robot_1, ... with --split/--segments)")
    ap.add_argument("--split", type=int, default=1, help="cut into N consecutive robot segments")
    ap.add_argument("--first-scan", type=int, default=0, help="start at this laser scan (0-based)")
    ap.add_argument("--scans", type=int, default=0, help="convert this many laser scans (0: all)")
    ap.add_argument("--segments", metavar="K:N,K:N,...",
                    help="instead of --split: one robot per piece of N scans from scan K, e.g. two passes "
                         "through the same rooms")
    ap.add_argument("--truth", metavar="CORRECTED_LOG",
                    help="log with ground-truth poses of the same scans (a Freiburg corrected log) for "
                         "OUT.truth.yaml; cuts move to the nearest scan it has")
    ap.add_argument("--relations", help="with --truth: score the truth poses against this relations file")
    ap.add_argument("--compress", choices=("none", "bz2", "lz4"), default="none", help="bag chunk compression")
    ap.add_argument("--tf-gap", nargs=2, type=float, metavar=("START", "SECONDS"),
                    help="fault injection: write no odometry (/odom, /tf) for SECONDS from START s after "
                         "each segment's start")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    a = ap.parse_args(argv)
    if a.split < 1:
        ap.error("--split must be >= 1")
    if a.first_scan < 0 or a.scans < 0:
        ap.error("--first-scan and --scans must be >= 0")
    if a.tf_gap and (a.tf_gap[0] < 0 or a.tf_gap[1] <= 0):
        ap.error("--tf-gap START SECONDS: START >= 0, SECONDS > 0")
    segments = None
    if a.segments:
        if a.split != 1 or a.first_scan or a.scans:
            ap.error("--segments replaces --split, --first-scan and --scans")
        try:
            segments = [tuple(int(v) for v in piece.split(":")) for piece in a.segments.split(",")]
            if any(len(sg) != 2 or sg[0] < 0 or sg[1] <= 0 for sg in segments) or len(segments) < 2:
                raise ValueError
        except ValueError:
            ap.error("--segments: two or more K:N pieces (first scan K >= 0, N > 0 scans), comma-separated")
    if a.relations and not a.truth:
        ap.error("--relations needs --truth")
    try:          # before reading the log: a bad --prefix fails at once
        robot_names(a.prefix, a.split, segments)
    except ConvertError as e:
        print("carmen_to_bag: %s" % e, file=sys.stderr)
        return 2
    if (a.split > 1 or segments) and not a.truth:
        print("carmen_to_bag: no --truth log: the truth file's poses are this log's own (raw odometry "
              "unless it is a corrected log)", file=sys.stderr)
    try:
        outputs, counts = convert(a.log, a.out, a.prefix, a.split, a.quiet, a.first_scan, a.scans, a.truth,
                                  a.relations, None if a.compress == "none" else a.compress, a.tf_gap, segments)
    except ConvertError as e:
        print("carmen_to_bag: %s" % e, file=sys.stderr)
        return 2
    except EOFError as e:                # a truncated .gz/.bz2
        print("carmen_to_bag: %s is truncated or corrupt (%s)" % (a.log, e), file=sys.stderr)
        return 2
    except OSError as e:                 # unreadable input, bad compressed data, unwritable output
        print("carmen_to_bag: %s" % e, file=sys.stderr)
        return 2
    print("carmen_to_bag: read %d laser, %d odometry lines (%d malformed, %d other skipped); wrote %d scans -> %s"
          % (counts["laser"], counts["odom"], counts["malformed"], counts["skipped"],
             counts.get("scans_written", 0), ", ".join(outputs)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
