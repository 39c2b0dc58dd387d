#!/usr/bin/env python3
"""rostest client: the simulator's start hold (sim_node ~start_after_topic).

Waits 3 s of sim time with no /<prefix>/ready (the robots must not move,
their lasers publish); sends robot_0's ready (still nobody moves: the team
starts together), then robot_1's; then both leave their start poses.
"""

import math
import threading
import unittest

import rospy
import rostest
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import Empty

from rostest_util import wait_for  # noqa: E402 (this folder is on sys.path)


class SimStartHold(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("sim_start_check")
        cls.robots = rospy.get_param("~robots")
        cls.lock = threading.Lock()
        cls.truth = {p: [] for p in cls.robots}
        cls.scans = {p: 0 for p in cls.robots}
        cls.now = [0.0]
        for p in cls.robots:
            rospy.Subscriber("/%s/base_pose_ground_truth" % p, Odometry, cls._on_truth, p, queue_size=500)
            rospy.Subscriber("/%s/base_scan" % p, LaserScan, cls._on_scan, p, queue_size=50)
        rospy.Subscriber("/clock", Clock, lambda m: cls.now.__setitem__(0, m.clock.to_sec()), queue_size=10)
        cls.ready = {p: rospy.Publisher("/%s/ready" % p, Empty, queue_size=1, latch=True) for p in cls.robots}

    @classmethod
    def _on_truth(cls, msg, p):
        with cls.lock:
            cls.truth[p].append((msg.header.stamp.to_sec(), msg.pose.pose.position.x, msg.pose.pose.position.y))

    @classmethod
    def _on_scan(cls, msg, p):
        with cls.lock:
            cls.scans[p] += 1

    def _travel(self, p):
        with self.lock:
            tr = list(self.truth[p])
        return max(math.hypot(x - tr[0][1], y - tr[0][2]) for _, x, y in tr) if tr else 0.0

    def test_hold_until_every_robot_is_ready(self):
        wait_for(lambda: self.now[0] >= 3.0 and all(self.truth.values()), 120, "3 s of sim time")
        for p in self.robots:
            self.assertLess(self._travel(p), 1e-6, "%s moved before any robot was ready" % p)
            self.assertGreater(self.scans[p], 10, "%s's laser does not publish while held" % p)
        self.ready[self.robots[0]].publish(Empty())
        t_first = self.now[0]
        wait_for(lambda: self.now[0] >= t_first + 2.0, 120, "2 s more of sim time")
        for p in self.robots:
            self.assertLess(self._travel(p), 1e-6, "%s moved before the last robot was ready" % p)
        for pub in list(self.ready.values())[1:]:
            pub.publish(Empty())
        wait_for(lambda: all(self._travel(p) > 0.2 for p in self.robots), 120, "the robots drive off")


if __name__ == "__main__":
    rostest.rosrun("mrslam", "sim_start_hold", SimStartHold)
