#!/usr/bin/env python3
"""rostest client of map_files.test: mrslam's map_server and map_saver against map files."""

import os
import subprocess
import sys
import tempfile
import threading
import unittest

import numpy as np
import rospy
import rostest
from nav_msgs.msg import MapMetaData, OccupancyGrid
from nav_msgs.srv import GetMap
from rosgraph_msgs.msg import Log

from mrslam import mapio
from mrslam.mapio import Grid
from mrslam.nodes.rosconv import OccupancyGridNp, grid_from_msg, grid_to_msg
from rostest_util import wait_for  # noqa: E402 (this folder is on sys.path)

PKG = "mrslam"


def rosrun(*args, timeout=120):
    return subprocess.run(["rosrun", PKG] + list(args), capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


def graded(width, height, origin, seed):
    """Cells of every value -1..100, and walls, at random."""
    rng = np.random.default_rng(seed)
    d = rng.integers(-1, 101, size=(height, width)).astype(np.int8)
    d[0, :] = 100
    d[:, 0] = 0
    return Grid(d, 0.05, origin)


def trinary(data, free_max=25, occupied_min=65):
    out = np.full(data.shape, -1, np.int8)
    out[(data >= 0) & (data <= free_max)] = 0
    out[data >= occupied_min] = 100
    return out


class MapFiles(unittest.TestCase):

    @classmethod
    def setUpClass(cls):
        rospy.init_node("map_files_check")
        cls.lock = threading.Lock()
        cls.saver_errors = []
        cls.tmp = tempfile.mkdtemp(prefix="mrslam_map_files_")
        cls.file = mapio.load_map(rospy.get_param("~map_file"))
        rospy.Subscriber("/rosout", Log, cls._on_log)

    @classmethod
    def _on_log(cls, msg):
        if msg.name.startswith("/map_saver") and msg.level >= Log.ERROR:
            with cls.lock:
                cls.saver_errors.append(msg.msg)

    def assert_same_grid(self, got, want, data=None):
        np.testing.assert_array_equal(got.data, want.data if data is None else data)
        self.assertAlmostEqual(got.resolution, want.resolution, places=6)
        np.testing.assert_allclose(got.origin, want.origin, atol=1e-6)

    def out(self, name):
        return os.path.join(self.tmp, name)

    def assert_served(self, ns, want):
        """The map_server in `ns` serves `want` in frame ns/map: latched on map, its info on
        map_metadata, and by static_map."""
        rospy.wait_for_service("/%s/static_map" % ns, timeout=60)
        served = rospy.ServiceProxy("/%s/static_map" % ns, GetMap)().map
        latched = rospy.wait_for_message("/%s/map" % ns, OccupancyGrid, timeout=60)
        meta = rospy.wait_for_message("/%s/map_metadata" % ns, MapMetaData, timeout=60)
        for msg in (served, latched):
            self.assertEqual(msg.header.frame_id, "%s/map" % ns)
            self.assert_same_grid(grid_from_msg(msg), want)
        self.assertEqual((meta.width, meta.height), (want.width, want.height))
        self.assertAlmostEqual(meta.resolution, want.resolution, places=6)
        o, yaw = meta.origin, want.origin[2]
        np.testing.assert_allclose([o.position.x, o.position.y, o.orientation.z, o.orientation.w],
                                   [want.origin[0], want.origin[1], np.sin(yaw / 2), np.cos(yaw / 2)],
                                   atol=1e-6)

    def test_served_map_is_the_file(self):
        self.assert_served("robot_0", self.file)

    def test_served_map_keeps_origin_and_yaw(self):
        g = graded(70, 50, (-3.2, 1.5, 0.3), seed=4)
        g.data = trinary(g.data)
        path = self.out("turned.yaml")
        mapio.save_map(g, path)
        server = subprocess.Popen(["rosrun", PKG, "map_server", path, "__ns:=robot_1",
                                   "_frame_id:=robot_1/map"], stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL)
        try:
            self.assert_served("robot_1", g)
        finally:
            server.terminate()
            server.communicate(timeout=60)

    def test_server_takes_map_server_s_deprecated_image_and_resolution(self):
        g = graded(60, 40, (-3.2, 1.5, 0.3), seed=5)
        g.data = trinary(g.data)
        pgm = mapio.save_map(g, self.out("bare.yaml"))
        server = subprocess.Popen(["rosrun", PKG, "map_server", pgm, "0.1", "__ns:=robot_2",
                                   "_frame_id:=robot_2/map"], stdout=subprocess.PIPE,
                                  stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL)
        negated = subprocess.Popen(["rosrun", PKG, "map_server", pgm, "0.1", "__ns:=robot_3",
                                    "_frame_id:=robot_3/map", "_negate:=1"],
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                   stdin=subprocess.DEVNULL)
        try:
            # the image alone: the given resolution, map_server's origin (0, 0, 0)
            self.assert_served("robot_2", Grid(g.data, 0.1, (0.0, 0.0, 0.0)))
            # ~negate as map_server's private parameter of that form: p = value / 255, so walls
            # read free and free space and unknown (205) occupied
            self.assert_served("robot_3", Grid(np.where(g.data == 100, 0, 100).astype(np.int8),
                                               0.1, (0.0, 0.0, 0.0)))
        finally:
            for p in (server, negated):
                p.terminate()
            out, _ = server.communicate(timeout=60)
            negated.communicate(timeout=60)
        self.assertIn("deprecated", out)

    def test_saver_round_trip_of_the_served_map(self):
        p = rosrun("map_saver", "-f", self.out("corridor"), "map:=/robot_0/map", "--timeout", "60")
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assert_same_grid(mapio.load_map(self.out("corridor.yaml")), self.file)
        self.assertIn("resolution: 0.05\n", open(self.out("corridor.yaml")).read())

    def test_saver_thresholds_and_raw_mode(self):
        g = graded(230, 170, (-3.2, 1.5, 0.3), seed=1)
        pub = rospy.Publisher("/graded", OccupancyGridNp, queue_size=1, latch=True)
        pub.publish(grid_to_msg(g, "robot_0/Global_map", rospy.Time.now()))
        p = rosrun("map_saver", "-f", self.out("graded"), "map:=/graded", "--timeout", "60")
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assert_same_grid(mapio.load_map(self.out("graded.yaml")), g, trinary(g.data))
        p = rosrun("map_saver", "-f", self.out("graded40"), "--occ", "80", "--free", "40",
                   "map:=/graded", "--timeout", "60")
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assert_same_grid(mapio.load_map(self.out("graded40.yaml")), g, trinary(g.data, 40, 80))
        p = rosrun("map_saver", "-f", self.out("graded_raw"), "--mode", "raw", "map:=/graded",
                   "--timeout", "60")
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assert_same_grid(mapio.load_map(self.out("graded_raw.yaml")), g)
        pub.unregister()

    def test_saver_takes_the_seeds_global_map_size(self):
        g = graded(3329, 2177, (-10.0, -12.5, 0.0), seed=2)
        g.resolution = 0.01
        pub = rospy.Publisher("/big", OccupancyGridNp, queue_size=1, latch=True)
        pub.publish(grid_to_msg(g, "robot_0/Global_map", rospy.Time.now()))
        p = rosrun("map_saver", "-f", self.out("big"), "map:=/big", "--timeout", "120")
        self.assertEqual(p.returncode, 0, p.stdout + p.stderr)
        self.assert_same_grid(mapio.load_map(self.out("big.yaml")), g, trinary(g.data))
        pub.unregister()

    def test_saver_skips_a_malformed_map_and_saves_the_next(self):
        bad = OccupancyGridNp()
        bad.info.width, bad.info.height, bad.info.resolution = 10, 10, 0.05
        bad.info.origin.orientation.w = 1.0
        bad.data = np.zeros(50, np.int8)               # 50 cells where the info says 100
        pub = rospy.Publisher("/mixed", OccupancyGridNp, queue_size=1, latch=True)
        pub.publish(bad)
        with self.lock:
            before = len(self.saver_errors)
        saver = subprocess.Popen(["rosrun", PKG, "map_saver", "-f", self.out("mixed"),
                                  "map:=/mixed", "--timeout", "120"],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                 stdin=subprocess.DEVNULL)
        try:
            wait_for(lambda: any("malformed" in m for m in self.saver_errors[before:]), 60,
                     "map_saver's error on the malformed map")
            self.assertIsNone(saver.poll(), "map_saver ended on a malformed map")
            with self.lock:
                before = len(self.saver_errors)
            empty = OccupancyGridNp()
            empty.info.resolution, empty.info.origin.orientation.w = 0.05, 1.0
            empty.data = np.zeros(0, np.int8)              # 0 x 0: no picture to write
            pub.publish(empty)
            wait_for(lambda: any("no cells" in m for m in self.saver_errors[before:]), 60,
                     "map_saver's error on the empty map")
            self.assertIsNone(saver.poll(), "map_saver ended on an empty map")
            good = graded(40, 30, (1.0, 2.0, 0.0), seed=3)
            pub.publish(grid_to_msg(good, "map", rospy.Time.now()))
            out, _ = saver.communicate(timeout=60)
        finally:
            if saver.poll() is None:
                saver.kill()
        self.assertEqual(saver.returncode, 0, out)
        self.assert_same_grid(mapio.load_map(self.out("mixed.yaml")), good, trinary(good.data))
        pub.unregister()

    def test_saver_without_a_map_gives_up_when_told(self):
        p = rosrun("map_saver", "-f", self.out("none"), "map:=/nobody_publishes_this",
                   "--timeout", "1")
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
        self.assertIn("no map on /nobody_publishes_this", p.stdout + p.stderr)
        self.assertFalse(os.path.exists(self.out("none.yaml")))

    def test_saver_into_a_missing_directory_fails_clearly(self):
        blocker = self.out("a_file")
        open(blocker, "w").close()
        p = rosrun("map_saver", "-f", os.path.join(blocker, "m"), "map:=/robot_0/map",
                   "--timeout", "60")
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
        self.assertIn("cannot write", p.stdout + p.stderr)

    def test_server_on_bad_files_says_why(self):
        p = rosrun("map_server", self.out("does_not_exist.yaml"))
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
        self.assertIn("does_not_exist.yaml", p.stderr)
        bad = self.out("bad.yaml")
        with open(bad, "w") as f:
            f.write("image: corridor.pgm\nresolution: -0.05\norigin: [0, 0, 0]\n")
        p = rosrun("map_server", bad)
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
        self.assertIn("resolution", p.stderr)
        pgm = mapio.save_map(self.file, self.out("image_only.yaml"))
        p = rosrun("map_server", pgm, "0.05m")
        self.assertEqual(p.returncode, 1, p.stdout + p.stderr)
        self.assertIn("resolution '0.05m' is not a number", p.stderr)


if __name__ == "__main__":
    rostest.rosrun(PKG, "map_files", MapFiles, sys.argv)
