"""carmen_to_bag: convert a CARMEN log into ROS 1 bags (written with the rosbags library).

    rosrun mrslam carmen_to_bag LOG OUT.bag [--prefix robot_0] [--split N]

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

``--split N`` cuts the log into N consecutive segments with equal numbers of
scans, written as ``OUT_robot_0.bag`` ... with prefixes robot_0 ...; every
segment gets its own odometry origin (its first pose is the origin) and its
time is shifted so that all segments start together (play them at once with
``rosbag play --clock``). ``OUT.truth.yaml`` records each segment's start pose
in the log frame and, for every pair, the pose of robot_l's odom frame in
robot_k's odom frame. The poses come from the log: for the Freiburg
*corrected* logs they are the SLAM-corrected ground truth; for a raw log they
are only odometry (the file says which, ``pose_source``).
"""

import argparse
import math
import os
import sys

import numpy as np
import yaml

from mrslam.carmen import LaserRecord, OdomRecord, read_log
from mrslam.geometry import between as _between

TF_MSG = "geometry_msgs/TransformStamped[] transforms\n"


class Progress:
    def __init__(self, total, label, stream=sys.stderr):
        self.total, self.label, self.stream, self.last = max(1, total), label, stream, -1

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

    def __init__(self, path, prefix, laser_offset, range_max):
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


def _usable_times(records):
    """(records in time order, their times, synthetic?).

    Log timestamps are used when the laser lines' are usable (at most 5 % not
    increasing; the records are then sorted by time, which also mends ODOM
    lines logged slightly out of order). Otherwise (all zero, or printed with
    too few digits) laser lines get synthetic times 0.1 s apart and the lines
    between two of them are spread evenly in between, in file order.
    """
    laser_t = np.array([r.stamp for r in records if isinstance(r, LaserRecord)], float)
    if len(laser_t) > 1 and np.mean(np.diff(laser_t) <= 0) <= 0.05:
        order = sorted(range(len(records)), key=lambda i: records[i].stamp)
        return [records[i] for i in order], np.array([records[i].stamp for i in order]), False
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
    return list(records), times, True


def convert(log, out, prefix="robot_0", split=1, quiet=False):
    records, counts = read_log(log)
    lasers = [r for r in records if isinstance(r, LaserRecord)]
    if not lasers:
        raise SystemExit("carmen_to_bag: %s has no FLASER or ROBOTLASER1 line" % log)
    records, times, synthetic = _usable_times(records)
    if synthetic:
        print("carmen_to_bag: %s: timestamps are not increasing (zero or low precision); "
              "using 10 Hz scan times instead" % log, file=sys.stderr)
    maxval = max(max(r.ranges) for r in lasers if r.ranges)
    robot_max = max((r.range_max for r in lasers), default=0.0)
    range_max = (robot_max if robot_max > 0 else maxval) - 0.01
    first = lasers[0]
    laser_offset = _between(first.odom, first.laser_pose)
    laser_idx = [i for i, r in enumerate(records) if isinstance(r, LaserRecord)]
    bounds = np.linspace(0, len(laser_idx), split + 1).astype(int)
    base, ext = os.path.splitext(out)
    outputs, truth = [], {"log": os.path.abspath(log), "segments": {}, "pairs": {},
                          "pose_source": ("log poses: SLAM-corrected ground truth for a *corrected* log, "
                                          "odometry for a raw log")}
    progress = None if quiet else Progress(len(records), "carmen_to_bag")
    done = 0
    t_start0 = times[0]
    starts = {}
    for k in range(split):
        p = prefix if split == 1 else "robot_%d" % k
        lo = laser_idx[bounds[k]] if bounds[k] < len(laser_idx) else len(records)
        hi = laser_idx[bounds[k + 1]] if bounds[k + 1] < len(laser_idx) else len(records)
        seg = range(lo, hi)
        if not len(seg):
            continue
        path = out if split == 1 else "%s_%s%s" % (base, p, ext or ".bag")
        w = BagWriter(path, p, laser_offset, range_max)
        origin = records[lo].odom
        starts[p] = origin
        shift = t_start0 - times[lo] + 1.0 if split > 1 else 0.0
        n_scans = 0
        for i in seg:
            r, t = records[i], times[i] + shift
            w.static(t)
            rel = _between(origin, r.odom) if split > 1 else r.odom
            if isinstance(r, OdomRecord):
                w.odom(t, rel, r.tv, r.rv)
            else:
                w.odom(t, rel)
                w.scan(t, r)
                n_scans += 1
            done += 1
            if progress and done % 1000 == 0:
                progress.update(done)
        w.close()
        outputs.append(path)
        truth["segments"][p] = {"bag": os.path.basename(path), "scans": n_scans,
                                "start_pose_in_log": [float(v) for v in origin],
                                "time_shift_s": float(shift)}
    if progress:
        progress.update(len(records))
        progress.done()
    for a in starts:
        for b in starts:
            if a != b:
                truth["pairs"]["%s->%s" % (a, b)] = [float(v) for v in _between(starts[a], starts[b])]
    if split > 1:
        with open(base + ".truth.yaml", "w") as f:
            f.write("# pairs 'a->b': pose [x m, y m, theta rad] of b's odom frame in a's odom frame\n")
            yaml.safe_dump(truth, f, sort_keys=False)
    return outputs, counts


def main(argv=None):
    ap = argparse.ArgumentParser(description="Convert a CARMEN log (FLASER, ROBOTLASER1, ODOM; "
                                             "plain/.gz/.bz2) into ROS 1 bags.")
    ap.add_argument("log")
    ap.add_argument("out", help="output bag (with --split: OUT_robot_K.bag and OUT.truth.yaml)")
    ap.add_argument("--prefix", default="robot_0", help="robot prefix of topics and frames")
    ap.add_argument("--split", type=int, default=1, help="cut into N robot segments")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    if a.split < 1:
        ap.error("--split must be >= 1")
    if not os.path.isfile(a.log):
        print("carmen_to_bag: no such log %s" % a.log, file=sys.stderr)
        return 2
    outputs, counts = convert(a.log, a.out, a.prefix, a.split, a.quiet)
    print("carmen_to_bag: %d laser, %d odometry lines (%d malformed, %d other skipped) -> %s"
          % (counts["laser"], counts["odom"], counts["malformed"], counts["skipped"], ", ".join(outputs)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
