#!/usr/bin/env python3
"""rostest client: one robot on a real-data bag whose odometry (/odom, /tf) has a gap.

The bag (carmen_to_bag --tf-gap START SECONDS --truth CORRECTED_LOG) records the gap
and the true poses of its scans in the robot's odom frame. Checks after the bag:
the SLAM node kept running through the gap (map->odom tf and maps published after
it, the map still growing), the gap was logged (a warning on /rosout naming it), and
the map is not corrupted: the bag's scans placed at their true poses hit the final
map's walls (within 2 cells) after the gap at least 0.8 times as often as before it.
(A SLAM pose of an arbitrary scan is no measure here: between processed scans the
node corrects odometry only at the next update, and this log's odometry errs by up
to 12 deg per step.)

Parameters (private): ~truth (OUT.truth.yaml), ~bag, ~robot, ~wall_timeout.
"""

import math
import threading
import unittest

import cv2
import numpy as np
import rosbag
import rospy
import rostest
import tf2_ros
import yaml
from nav_msgs.msg import OccupancyGrid
from rosgraph_msgs.msg import Clock, Log

from mrslam.geometry import between, compose
from rostest_util import wait_for  # noqa: E402 (this folder is on sys.path)


def pose(t):
    q, p = t.transform.rotation, t.transform.translation
    return p.x, p.y, math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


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
        cls.lock = threading.Lock()
        cls.maps, cls.logs, cls.clock, cls.last_map = [], [], [0.0], None
        cls.scans, cls.laser_offset = {}, (0.0, 0.0, 0.0)
        wanted = {round(p[0], 3) for p in cls.true_poses}
        with rosbag.Bag(rospy.get_param("~bag")) as bag:
            for topic, msg, _ in bag.read_messages(topics=["/%s/base_scan" % cls.robot, "/tf_static"]):
                if topic == "/tf_static":
                    for t in msg.transforms:
                        if t.child_frame_id.endswith("base_laser_link"):
                            cls.laser_offset = pose(t)
                elif round(msg.header.stamp.to_sec(), 3) in wanted:
                    cls.scans[round(msg.header.stamp.to_sec(), 3)] = msg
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

    def test_map_not_corrupted(self):
        # the true scans (laser endpoints at the true poses) against the final map: the part of
        # the mission after the gap must agree with the map as well as the part before it
        with self.lock:
            grid = self.last_map
        self.assertIsNotNone(grid, "no map")
        occ = (np.asarray(grid.data, np.int8).reshape(grid.info.height, grid.info.width) >= 65)
        occ = cv2.dilate(occ.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0      # within 2 cells
        res, ox, oy = grid.info.resolution, grid.info.origin.position.x, grid.info.origin.position.y

        def agreement(poses):
            hit = n = 0
            for t, x, y, th in poses:
                scan = self.scans.get(round(t, 3))
                if scan is None:
                    continue
                lx, ly, lth = compose((x, y, th), self.laser_offset)
                r = np.asarray(scan.ranges, float)
                a = scan.angle_min + scan.angle_increment * np.arange(len(r))
                ok = np.isfinite(r) & (r > scan.range_min) & (r < min(scan.range_max, 15.0))
                px = lx + r[ok] * np.cos(lth + a[ok])
                py = ly + r[ok] * np.sin(lth + a[ok])
                i = np.floor((px - ox) / res).astype(int)
                j = np.floor((py - oy) / res).astype(int)
                inside = (i >= 0) & (j >= 0) & (i < grid.info.width) & (j < grid.info.height)
                hit += int(np.count_nonzero(occ[j[inside], i[inside]]))
                n += len(px)
            return hit / n if n else None, n

        before = agreement([p for p in self.true_poses if p[0] < self.gap[0]])
        after = agreement([p for p in self.true_poses if p[0] > self.gap[1]])
        rospy.loginfo("bag_tf_gap_check: true endpoints on the map's walls: %.3f of %d before the gap, "
                      "%.3f of %d after", before[0], before[1], after[0], after[1])
        print("true endpoints on the map's walls: before the gap %.3f (%d), after %.3f (%d)"
              % (before[0], before[1], after[0], after[1]))
        self.assertGreater(before[1], 1000)
        self.assertGreater(after[1], 1000)
        self.assertGreater(after[0], 0.8 * before[0], "after the gap the map disagrees with the true scans")


if __name__ == "__main__":
    rostest.rosrun("mrslam", "bag_tf_gap_check", BagTfGapCheck)
