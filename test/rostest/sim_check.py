#!/usr/bin/env python3
"""rostest client for the simulator: topics, rates, tf, clock, teammates in the scans.

Parameters (private): ~world (world file the sim runs), ~robots (list of
prefixes), ~check_until (sim time [s] to collect), ~scan_rate, ~odom_rate [Hz].
"""

import math
import threading
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan

from mrslam.sim import load_world
from rostest_util import wait_for  # noqa: E402 (this folder is on sys.path)

PKG = "mrslam"


class SimCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("sim_check")
        cls.robots = rospy.get_param("~robots")
        cls.until = float(rospy.get_param("~check_until", 60.0))
        cls.world = load_world(rospy.get_param("~world"))
        cls.lock = threading.Lock()
        cls.scans = {p: [] for p in cls.robots}
        cls.odom = {p: [] for p in cls.robots}
        cls.truth = {p: [] for p in cls.robots}
        cls.clock = []
        cls.tf = tf2_ros.Buffer(cache_time=rospy.Duration(600))
        cls.tfl = tf2_ros.TransformListener(cls.tf)
        for p in cls.robots:
            rospy.Subscriber("/%s/base_scan" % p, LaserScan, cls._store, (cls.scans, p),
                             queue_size=2000, tcp_nodelay=True)
            rospy.Subscriber("/%s/odom" % p, Odometry, cls._store, (cls.odom, p), queue_size=5000,
                             tcp_nodelay=True)
            rospy.Subscriber("/%s/base_pose_ground_truth" % p, Odometry, cls._store, (cls.truth, p),
                             queue_size=5000, tcp_nodelay=True)
        rospy.Subscriber("/clock", Clock, lambda m: cls.clock.append(m.clock.to_sec()), queue_size=5000)
        wait_for(lambda: cls.clock and cls.clock[-1] >= cls.until, 600, "sim time %.0f s" % cls.until)

    @classmethod
    def _store(cls, msg, args):
        store, p = args
        with cls.lock:
            store[p].append(msg)

    def _rate_check(self, msgs, rate, what):
        stamps = np.array([m.header.stamp.to_sec() for m in msgs])
        stamps = stamps[(stamps >= 1.0) & (stamps <= self.until - 1.0)]
        expected = (self.until - 2.0) * rate
        self.assertGreaterEqual(len(stamps), 0.95 * expected, "%s: %d messages, expected ~%.0f"
                                % (what, len(stamps), expected))
        self.assertLessEqual(len(stamps), 1.05 * expected + 1, what)
        self.assertAlmostEqual(float(np.median(np.diff(stamps))), 1.0 / rate, delta=0.1 / rate, msg=what)

    def test_rates_of_scans_and_odometry(self):
        scan_rate = float(rospy.get_param("~scan_rate", 10.0))
        odom_rate = float(rospy.get_param("~odom_rate", 50.0))
        for p in self.robots:
            self._rate_check(self.scans[p], scan_rate, "%s/base_scan" % p)
            self._rate_check(self.odom[p], odom_rate, "%s/odom" % p)
            self._rate_check(self.truth[p], odom_rate, "%s/base_pose_ground_truth" % p)

    def test_scan_shape_and_frames(self):
        for p in self.robots:
            s = self.scans[p][-1]
            self.assertEqual(s.header.frame_id, p + "/base_laser_link")
            self.assertEqual(len(s.ranges), 683)
            self.assertAlmostEqual(s.angle_max - s.angle_min, math.radians(240), places=4)
            self.assertAlmostEqual(s.range_min, 0.02, places=5)
            self.assertAlmostEqual(s.range_max, 5.6, places=5)
            r = np.array(s.ranges)
            finite = r[np.isfinite(r)]
            self.assertGreater(len(finite), 100)
            self.assertTrue(((finite >= s.range_min) & (finite <= s.range_max)).all())
            self.assertEqual(self.odom[p][-1].header.frame_id, p + "/odom")
            self.assertEqual(self.odom[p][-1].child_frame_id, p + "/base_link")

    def test_clock_is_monotonic_and_covers_the_run(self):
        c = np.array(self.clock)
        self.assertTrue((np.diff(c) > 0).all())
        self.assertGreaterEqual(c[-1], self.until)

    def test_tf_tree_per_robot(self):
        for p in self.robots:
            t = self.tf.lookup_transform(p + "/odom", p + "/base_laser_link", rospy.Time(0),
                                         rospy.Duration(5))
            self.assertEqual(t.child_frame_id, p + "/base_laser_link")
            o = self.odom[p][-1]
            t2 = self.tf.lookup_transform(p + "/odom", p + "/base_link", o.header.stamp,
                                          rospy.Duration(5))
            self.assertAlmostEqual(t2.transform.translation.x, o.pose.pose.position.x, places=6)

    def test_odometry_drifts_but_stays_close_to_truth(self):
        for p in self.robots:
            o, g = self.odom[p][-1], self.truth[p][-1]
            x0, y0, th0 = self.world.robot(p).start
            c, s = math.cos(th0), math.sin(th0)
            ox, oy = o.pose.pose.position.x, o.pose.pose.position.y
            est = (x0 + c * ox - s * oy, y0 + s * ox + c * oy)
            err = math.hypot(est[0] - g.pose.pose.position.x, est[1] - g.pose.pose.position.y)
            self.assertLess(err, 2.0, "%s odometry is %.2f m off after %.0f s" % (p, err, self.until))

    def test_teammate_appears_in_scans(self):
        """Some scan of some robot hits a teammate's body circle where no wall is in the way."""
        caster = self.world.caster
        found = []
        with self.lock:     # the sim keeps running: scans and truth copied at one moment
            scans = {p: list(self.scans[p]) for p in self.robots}
            truth = {q: list(self.truth[q]) for q in self.robots}
        stamps = {q: np.array([m.header.stamp.to_sec() for m in truth[q]]) for q in self.robots}
        for p in self.robots:
            lx, ly, lth = self.world.robot(p).laser.pose
            for s in scans[p][::2]:
                ts = s.header.stamp.to_sec()
                poses = {}
                for q in self.robots:
                    i = int(np.argmin(np.abs(stamps[q] - ts)))
                    m = truth[q][i]
                    qq = m.pose.pose.orientation
                    poses[q] = (m.pose.pose.position.x, m.pose.pose.position.y,
                                math.atan2(2 * qq.w * qq.z, 1 - 2 * qq.z * qq.z))
                x, y, th = poses[p]
                x, y, th = x + math.cos(th) * lx - math.sin(th) * ly, y + math.sin(th) * lx + math.cos(th) * ly, th + lth
                for q in self.robots:
                    if q == p:
                        continue
                    qx, qy, _ = poses[q]
                    rad = self.world.robot(q).radius
                    d = math.hypot(qx - x, qy - y)
                    if d > s.range_max - 0.3:
                        continue
                    bearing = math.atan2(qy - y, qx - x) - th
                    bearing = math.atan2(math.sin(bearing), math.cos(bearing))
                    i = int(round((bearing - s.angle_min) / s.angle_increment))
                    if not 0 <= i < len(s.ranges):
                        continue
                    wall = caster.cast(x, y, th + s.angle_min + i * s.angle_increment, 1.0, 1, 10.0)[0]
                    if wall < d:
                        continue   # behind a wall: must not be seen, nothing to check here
                    r = s.ranges[i]
                    if abs(r - (d - rad)) < 0.06:
                        found.append((p, q, ts, d))
        self.assertTrue(found, "no scan shows a teammate's body")


if __name__ == "__main__":
    rostest.rosrun(PKG, "sim_check", SimCheck)
