#!/usr/bin/env python3
"""rostest client for slam_node on a bag: map, metadata, tf map->odom, entropy, dynamic_map."""

import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from nav_msgs.msg import MapMetaData, OccupancyGrid
from nav_msgs.srv import GetMap
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64
from rostest_util import wait_for  # noqa: E402 (this folder is on sys.path)


class SlamCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("slam_check")
        ns = rospy.get_param("~ns")
        cls.ns = ns
        cls.maps, cls.meta, cls.entropy, cls.clock = [], [], [], [0.0]
        rospy.Subscriber("/%s/map" % ns, OccupancyGrid, cls.maps.append)
        rospy.Subscriber("/%s/map_metadata" % ns, MapMetaData, cls.meta.append)
        rospy.Subscriber("/%s/slam/entropy" % ns, Float64, cls.entropy.append)
        rospy.Subscriber("/clock", Clock, lambda m: cls.clock.__setitem__(0, m.clock.to_sec()))
        cls.tf = tf2_ros.Buffer()
        cls.tfl = tf2_ros.TransformListener(cls.tf)
        until = float(rospy.get_param("~until"))
        wait_for(lambda: cls.clock[0] >= until, 240, "bag time %.0f" % until)
        wait_for(lambda: cls.maps, 30, "a map")

    def test_map_frame_resolution_and_known_cells(self):
        m = self.maps[-1]
        self.assertEqual(m.header.frame_id, self.ns + "/map")
        self.assertAlmostEqual(m.info.resolution, 0.05, places=5)
        d = np.array(m.data, np.int8)
        self.assertEqual(d.size, m.info.width * m.info.height)
        known = np.count_nonzero(d >= 0)
        occ = np.count_nonzero(d == 100)
        # 200 scans around a block of the CSAIL building: hundreds of square metres known and
        # well over 100 m of wall (one cell thick at 0.05 m), walls a minority of the known cells
        self.assertGreater(known * 0.05 ** 2, 100.0)
        self.assertGreater(occ * 0.05, 100.0)
        self.assertLess(occ, 0.3 * known)
        self.assertTrue(set(np.unique(d)) <= {-1, 0, 100})
        self.assertGreaterEqual(len(self.maps), 2, "the map is republished as it grows")
        self.assertEqual(self.meta[-1].width, m.info.width)

    def test_map_load_time_is_when_the_map_began(self):
        # kept for the whole map (the stamp of its first scan), while the header stamps move on:
        # how a restarted node (a new map) is told from an update (mrslam.relay.MapStart)
        began = {m.info.map_load_time for m in self.maps}
        self.assertEqual(len(began), 1, began)
        self.assertFalse(next(iter(began)).is_zero())
        self.assertLessEqual(next(iter(began)), self.maps[0].header.stamp)
        self.assertGreater(len({m.header.stamp for m in self.maps}), 1)

    def test_map_to_odom_tf(self):
        t = self.tf.lookup_transform(self.ns + "/map", self.ns + "/odom", rospy.Time(0), rospy.Duration(5))
        self.assertEqual(t.header.frame_id, self.ns + "/map")
        q = t.transform.rotation
        self.assertAlmostEqual(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0, places=6)
        self.assertLess(abs(t.transform.translation.x), 20.0)

    def test_entropy_published(self):
        self.assertTrue(self.entropy)
        self.assertTrue(all(np.isfinite(e.data) and e.data >= 0 for e in self.entropy))

    def test_dynamic_map_service(self):
        rospy.wait_for_service("/%s/dynamic_map" % self.ns, 10)
        res = rospy.ServiceProxy("/%s/dynamic_map" % self.ns, GetMap)()
        self.assertEqual(res.map.header.frame_id, self.ns + "/map")
        self.assertGreater(res.map.info.width, 0)


if __name__ == "__main__":
    rostest.rosrun("mrslam", "slam_check", SlamCheck)
