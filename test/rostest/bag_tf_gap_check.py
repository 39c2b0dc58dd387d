#!/usr/bin/env python3
"""rostest client: one robot on a real-data bag whose odometry (/odom, /tf) has a gap.

The bag (carmen_to_bag --tf-gap START SECONDS --truth CORRECTED_LOG) records the gap
and the true poses of its scans in the robot's odom frame. Checks after the bag:
the SLAM node kept running through the gap (map->odom tf and maps published after
it, the map still growing), the gap was logged (a warning on /rosout naming it), and
the map is not torn at the gap: the SLAM's relative motion between the true poses just
before and just after the gap is within ~tol_across_m and ~tol_deg of the true motion, and
between consecutive true poses (about 1 m apart) in the 30 s after it within ~tol_m
(the relative-motion metric of Kuemmerle et al. 2009).

Parameters (private): ~truth (OUT.truth.yaml), ~robot, ~tol_m, ~tol_across_m, ~tol_deg, ~wall_timeout.
"""

import math
import threading
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
import yaml
from nav_msgs.msg import OccupancyGrid
from rosgraph_msgs.msg import Clock, Log

from mrslam.geometry import between, compose
from mrslam.nodes.rosconv import quaternion_to_yaw
from rostest_util import wait_for  # noqa: E402 (this folder is on sys.path)


def pose(t):
    q, p = t.transform.rotation, t.transform.translation
    return p.x, p.y, quaternion_to_yaw(q)


class BagTfGapCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("bag_tf_gap_check")
        with open(rospy.get_param("~truth")) as f:
            truth = yaml.safe_load(f)
        cls.robot = rospy.get_param("~robot", "robot_0")
        seg = truth["segments"][cls.robot]
        cls.gap = (seg["tf_gap"]["from"], seg["tf_gap"]["to"])
        cls.end = seg["bag_time"][1]
        cls.true_poses = seg["true_poses"]
        cls.tol_m = float(rospy.get_param("~tol_m", 0.3))
        cls.tol_deg = float(rospy.get_param("~tol_deg", 3.0))
        cls.tol_across_m = float(rospy.get_param("~tol_across_m", cls.tol_m))
        cls.lock = threading.Lock()
        cls.maps, cls.logs, cls.clock, cls.last_map = [], [], [0.0], None
        cls.tf = tf2_ros.Buffer(cache_time=rospy.Duration(3600))
        cls.tfl = tf2_ros.TransformListener(cls.tf)
        rospy.Subscriber("/%s/map" % cls.robot, OccupancyGrid, cls._on_map, queue_size=5)
        rospy.Subscriber("/rosout", Log, cls._on_log, queue_size=500)
        rospy.Subscriber("/clock", Clock, lambda m: cls.clock.__setitem__(0, m.clock.to_sec()), queue_size=1)
        wait_for(lambda: cls.clock[0] >= cls.end + 5.0, float(rospy.get_param("~wall_timeout", 300.0)),
                 "bag time %.0f" % (cls.end + 5.0))

    @classmethod
    def _on_map(cls, msg):
        known = np.count_nonzero(np.asarray(msg.data, np.int8) >= 0) * msg.info.resolution ** 2
        with cls.lock:
            cls.maps.append((msg.header.stamp.to_sec(), known))
            cls.last_map = msg

    @classmethod
    def _on_log(cls, msg):
        if msg.level >= Log.WARN:
            with cls.lock:
                cls.logs.append((msg.header.stamp.to_sec(), msg.name, msg.msg))

    def test_keeps_mapping_after_the_gap(self):
        after = [(t, k) for t, k in self.maps if t > self.gap[1]]
        before = [(t, k) for t, k in self.maps if t < self.gap[0]]
        self.assertTrue(before, "no map before the gap")
        self.assertGreaterEqual(len(after), 2, "maps after the gap: %s" % after)
        self.assertGreater(after[-1][1], before[-1][1], "the map stopped growing at the gap")
        t = self.tf.lookup_transform(self.robot + "/map", self.robot + "/base_link", rospy.Time(0))
        self.assertGreater(t.header.stamp.to_sec(), self.gap[1], "no pose of the robot after the gap")

    def test_gap_is_logged(self):
        near = [m for m in self.logs if self.gap[0] - 1.0 <= m[0] <= self.gap[1] + 30.0 and "slam" in m[1]]
        self.assertTrue(near, "no warning of the SLAM node at the gap; all warnings: %s" % self.logs)

    def slam_pose(self, t):
        """The SLAM pose of the scan at t: odometry at t, corrected by map->odom as published once
        the node had processed that scan (map->odom is stamped when sent, after the scan)."""
        odom = self.tf.lookup_transform(self.robot + "/odom", self.robot + "/base_link", rospy.Time(t))
        corr = self.tf.lookup_transform(self.robot + "/map", self.robot + "/odom", rospy.Time(t + 0.3))
        return compose(pose(corr), pose(odom))

    def test_no_seam_at_the_gap(self):
        # relative motion (Kuemmerle et al. 2009) between consecutive true poses, across the gap
        # and after it: a map torn at the gap shows as a wrong motion across it or right after it
        # (poses inside the gap are left out: tf interpolates the odometry across it)
        poses = [p for p in self.true_poses if not self.gap[0] <= p[0] <= self.gap[1] and p[0] < self.end - 0.5]
        errs = []
        for a, b in zip(poses, poses[1:]):
            if b[0] <= self.gap[0] or b[0] > self.gap[1] + 30.0:
                continue
            try:
                est = between(self.slam_pose(a[0]), self.slam_pose(b[0]))
            except (tf2_ros.LookupException, tf2_ros.ExtrapolationException, tf2_ros.ConnectivityException):
                continue
            e = between(between(a[1:], b[1:]), est)
            errs.append((round(a[0] - self.gap[0], 1), round(b[0] - self.gap[0], 1), round(math.hypot(e[0], e[1]), 3),
                         round(abs(math.degrees(e[2])), 2)))
        print("relative motion errors (from, to [s after the gap's start], m, deg): %s" % errs)
        rospy.loginfo("bag_tf_gap_check: relative motion errors across and after the gap: %s", errs)
        self.assertGreaterEqual(len(errs), 4, errs)
        across = errs[0]
        self.assertLess(across[0], 0.0, "no true pose before the gap: %s" % errs)
        # across the gap: translation and rotation; after it, translation (a single relation's
        # rotation error is 1.9 +- 1.7 deg on Intel even without a gap: too noisy to bound each one)
        self.assertLess(across[2], self.tol_across_m, "torn at the gap: %s" % errs)
        self.assertLess(across[3], self.tol_deg, "torn at the gap: %s" % errs)
        self.assertLess(max(e[2] for e in errs), self.tol_m, errs)


if __name__ == "__main__":
    rostest.rosrun("mrslam", "bag_tf_gap_check", BagTfGapCheck)
