#!/usr/bin/env python3
"""rostest client: robot_0's merger when its own SLAM node restarts (merger_slam_restart.test).

Plays the sim clock, robot_0's SLAM node (``/robot_0/map``, whose ``info.map_load_time`` stays
at the time its map began, as mrslam's SLAM node keeps it), its robot table (robot_1
discovered) and its map_exchange (robot_1's map on ``/robot_0/robot_1/maps``). robot_1's map
is all free space: nothing to align on, so it is placed only by the known start poses.

1. robot_1 is merged at its known placement (5 m to the east) and offered for relaying,
   with the map_began of the own map; three updates of the own map (same map_load_time,
   new stamps and cells) each reach the global map and are no restart.
2. The SLAM node restarts: a new map (another size, another origin) with a new
   map_load_time. The merger warns once, publishes contributions of the new frame
   without robot_1 (its placement was made in the ended frame), renders a global map of
   the new own map alone, and tries to align robot_1 to the new map (and, on these
   maps, fails); a later update of the new map is no second restart. A tf listener that
   held robot_1's frame under robot_0/Global_map loses it (it hangs from robot_0/unplaced).
"""

import json
import sys
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
from nav_msgs.msg import OccupancyGrid
from rosgraph_msgs.msg import Clock, Log
from std_msgs.msg import String

from mrslam.mapio import Grid
from mrslam.msg import RobotState, Team
from mrslam.nodes.rosconv import contributions_to_msg, grid_to_msg, MapContributionsNp, OccupancyGridNp
from mrslam.relay import Contribution
from rostest_util import wait_for  # noqa: E402 (this folder is on sys.path)

PKG = "mrslam"
RES = 0.05
MATE_X = 5.0          # robot_1's map frame in robot_0's, from the launch file's known start poses
GLOBAL, MATE_FRAME = "robot_0/Global_map", "robot_0/robot_1/map"


def free(v):
    """map_server's reading of a cell value (free_thresh 0.196, occupied_thresh 0.65)."""
    return v is not None and 0 <= v < 19.6


def occupied(v):
    return v is not None and v > 65


def room(width, height, origin, rng):
    """A free room with walls round it and a few random wall stubs inside."""
    d = np.zeros((height, width), np.int8)
    d[0, :] = d[-1, :] = d[:, 0] = d[:, -1] = 100
    for _ in range(6):
        r, c = rng.integers(5, height - 5), rng.integers(5, width - 15)
        d[r, c:c + 10] = 100
    return Grid(d, RES, origin)


class _MergerCheck(unittest.TestCase):
    """What both scenarios play and watch (no test of its own)."""

    @classmethod
    def setUpClass(cls):
        rospy.init_node("merger_restart_check")
        cls.lock = threading.Lock()
        cls.sim = 1.0
        cls.contribs, cls.globals, cls.warnings, cls.diag = [], [], [], None
        cls.clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
        threading.Thread(target=cls._clock, daemon=True).start()
        cls.map_pub = rospy.Publisher("/robot_0/map", OccupancyGridNp, queue_size=1, latch=True)
        cls.team_pub = rospy.Publisher("/robot_0/team", Team, queue_size=1, latch=True)
        cls.mate_pub = rospy.Publisher("/robot_0/robot_1/maps", MapContributionsNp, queue_size=1,
                                       latch=True)
        rospy.Subscriber("/robot_0/contributions", MapContributionsNp, cls._on_contribs)
        rospy.Subscriber("/robot_0/global_map", OccupancyGrid, cls._on_global)
        rospy.Subscriber("/robot_0/merger/alignments", String, cls._on_diag)
        rospy.Subscriber("/rosout", Log, cls._on_log)     # every message once, from the node
        cls.rng = np.random.default_rng(5)
        cls.tf_buffer = tf2_ros.Buffer()
        cls.tf_listener = tf2_ros.TransformListener(cls.tf_buffer)

    @classmethod
    def _clock(cls):
        while not rospy.is_shutdown():
            with cls.lock:
                cls.sim += 0.02
                t = cls.sim
            try:
                cls.clock_pub.publish(Clock(clock=rospy.Time.from_sec(t)))
            except rospy.ROSException:      # shutting down
                return
            time.sleep(0.005)

    @classmethod
    def now(cls):
        with cls.lock:
            return rospy.Time.from_sec(cls.sim)

    @classmethod
    def _on_contribs(cls, msg):
        with cls.lock:
            cls.contribs.append(msg)

    @classmethod
    def _on_global(cls, msg):
        with cls.lock:
            cls.globals.append(msg)

    @classmethod
    def _on_diag(cls, msg):
        with cls.lock:
            cls.diag = json.loads(msg.data)

    @classmethod
    def _on_log(cls, msg):
        if msg.name == "/robot_0/merger" and msg.level >= Log.WARN:
            with cls.lock:
                cls.warnings.append((msg.header.stamp.to_sec(), msg.msg))

    # ---- what the test plays ---------------------------------------------------------------
    def publish_own(self, grid, began):
        self.map_pub.publish(grid_to_msg(grid, "robot_0/map", self.now(), made=began))

    def publish_team(self):
        me = RobotState(prefix="robot_0", ip="127.0.1.1", state=RobotState.SELF, discovered=True)
        mate = RobotState(prefix="robot_1", ip="127.0.1.2", state=RobotState.GOOD_LINK,
                          discovered=True, link_quality=100.0, lq=1.0, nlq=1.0, etx=1.0,
                          last_seen=self.now())
        msg = Team(self_prefix="robot_0", robots=[me, mate])
        msg.header.stamp = self.now()
        self.team_pub.publish(msg)

    def publish_mate(self):
        grid = Grid(np.zeros((40, 40), np.int8), RES, (0.0, 0.0, 0.0))     # free space only
        stamp = self.now().to_sec()
        c = Contribution("robot_1", "", (0.0, 0.0, 0.0), stamp, grid, "robot_1", 1000.0)
        self.mate_pub.publish(contributions_to_msg([c], "robot_1/map", self.now()))

    # ---- what the merger publishes ---------------------------------------------------------
    def last_contribs(self, began):
        """The newest contributions message of the own map that began at `began`, or None."""
        with self.lock:
            got = [m for m in self.contribs if m.map_began == began]     # exact, as it was set
        return got[-1] if got else None

    def global_cell(self, x, y):
        """The newest global map's value at (x, y) [m] in robot_0/Global_map (None outside)."""
        with self.lock:
            g = self.globals[-1] if self.globals else None
        if g is None:
            return None
        i = int((x - g.info.origin.position.x) / g.info.resolution)
        j = int((y - g.info.origin.position.y) / g.info.resolution)
        if not (0 <= i < g.info.width and 0 <= j < g.info.height):
            return None
        return g.data[j * g.info.width + i]

    def restart_warnings(self):
        with self.lock:
            return [m for _, m in self.warnings if "my SLAM map began anew" in m]

    def update_own(self, grid, began, row, col):
        """An update of the own map (same map_load_time, a new stamp, a new wall cell), waited
        for in the global map."""
        grid.data[row, col] = 100
        self.publish_own(grid, began)
        x, y = grid.origin[0] + (col + 0.5) * RES, grid.origin[1] + (row + 0.5) * RES
        wait_for(lambda: occupied(self.global_cell(x, y)), 60, "the update at (%d, %d) in the "
                 "global map" % (row, col))


class MergerRestart(_MergerCheck):
    def test_restart_of_the_own_slam_node(self):
        wait_for(lambda: self.clock_pub.get_num_connections() > 0
                 and self.map_pub.get_num_connections() > 0, 60, "the merger")
        began1 = self.now()
        own = room(60, 60, (-1.5, -1.5, 0.0), self.rng)
        own.data[20:31, 30] = 0                   # the cells the updates below mark
        self.publish_own(own, began1)
        self.publish_team()
        wait_for(lambda: self.mate_pub.get_num_connections() > 0, 60,
                 "the merger subscribing to robot_1's maps")
        self.publish_mate()

        # 1. robot_1 merged at its known placement, in the frame of the map that began at began1
        def placed():
            m = self.last_contribs(began1)
            return m is not None and any(c.robot == "robot_1" for c in m.contributions)
        wait_for(placed, 60, "robot_1 placed from the known start poses")
        c1 = [c for c in self.last_contribs(began1).contributions if c.robot == "robot_1"][0]
        self.assertAlmostEqual(c1.pose.x, MATE_X, places=6)
        self.assertAlmostEqual(c1.pose.y, 0.0, places=6)
        wait_for(lambda: free(self.global_cell(MATE_X + 1.0, 1.0)), 60,
                 "robot_1's free space in the global map")
        wait_for(lambda: self.tf_buffer.can_transform(GLOBAL, MATE_FRAME, rospy.Time(0)), 60,
                 "tf %s -> %s" % (GLOBAL, MATE_FRAME))
        t = self.tf_buffer.lookup_transform(GLOBAL, MATE_FRAME, rospy.Time(0)).transform
        self.assertAlmostEqual(t.translation.x, MATE_X, places=6)
        for k in range(3):       # updates of the same map: a new stamp, a new wall cell
            self.update_own(own, began1, 20 + 5 * k, 30)
        self.assertEqual(self.restart_warnings(), [])
        self.assertTrue(free(self.global_cell(MATE_X + 1.0, 1.0)), "robot_1 dropped by an update")

        # 2. the SLAM node restarts: a new map (50 x 40 cells from (-0.5, -1.0)), a new start time
        began2 = self.now()
        self.assertGreater(began2.to_sec(), began1.to_sec())
        new = room(50, 40, (-0.5, -1.0, 0.0), self.rng)
        new.data[10, 10] = 0                      # the cell the update below marks
        self.publish_own(new, began2)

        def dropped():
            m = self.last_contribs(began2)
            return m is not None and all(c.robot != "robot_1" for c in m.contributions)
        wait_for(dropped, 60, "contributions of the new map frame without robot_1")
        # this listener held robot_1's frame under Global_map; it must not keep the old placement
        wait_for(lambda: not self.tf_buffer.can_transform(GLOBAL, MATE_FRAME, rospy.Time(0)), 60,
                 "tf listeners losing %s under %s" % (MATE_FRAME, GLOBAL))
        self.assertTrue(self.tf_buffer.can_transform("robot_0/unplaced", MATE_FRAME, rospy.Time(0)))
        wait_for(lambda: self.restart_warnings(), 30, "the merger's warning")

        def only_new():
            with self.lock:
                g = self.globals[-1] if self.globals else None
            return (g is not None and g.info.width * g.info.resolution < 2.6
                    and g.info.height * g.info.resolution < 2.1)
        wait_for(only_new, 60, "a global map of the new own map alone")
        self.assertIsNone(self.global_cell(MATE_X + 1.0, 1.0))

        def tried_again():      # robot_1 aligned to the new map (free space only: no alignment)
            with self.lock:
                d = (self.diag or {}).get("robot_1")
            return d is not None and d["last"] is not None and not d.get("known")
        wait_for(tried_again, 60, "an alignment of robot_1 to the new map")
        with self.lock:
            d = self.diag["robot_1"]
        self.assertIsNone(d["accepted"], d)
        self.publish_mate()                       # a new map of robot_1: aligned, not placed
        self.update_own(new, began2, 10, 10)
        self.assertEqual(len(self.restart_warnings()), 1, self.restart_warnings())
        self.assertTrue(dropped(), "robot_1 placed again in the new frame by the old known poses")
        self.assertFalse(self.tf_buffer.can_transform(GLOBAL, MATE_FRAME, rospy.Time(0)))


class MergerRestartBeforeMaps(_MergerCheck):
    """merger_restart_before_maps.test: robot_1 placed by the known start poses alone (its map
    never comes); the own SLAM node restarts: robot_1's frame must leave Global_map on tf."""

    def test_restart_before_any_map_of_a_teammate(self):
        wait_for(lambda: self.clock_pub.get_num_connections() > 0
                 and self.map_pub.get_num_connections() > 0, 60, "the merger")
        wait_for(lambda: self.tf_buffer.can_transform(GLOBAL, MATE_FRAME, rospy.Time(0)), 60,
                 "tf %s -> %s from the known start poses" % (GLOBAL, MATE_FRAME))
        began1 = self.now()
        own = room(60, 60, (-1.5, -1.5, 0.0), self.rng)
        own.data[20, 30] = 0
        self.publish_own(own, began1)
        self.publish_team()
        # the first map merged (its wall corner), then an update: the merger knows the node keeps
        # map_load_time (one subscriber queue slot: two maps published at once may be one)
        wait_for(lambda: occupied(self.global_cell(-1.5 + 0.5 * RES, -1.5 + 0.5 * RES)), 60,
                 "the first own map in the global map")
        self.update_own(own, began1, 20, 30)
        self.assertEqual(self.restart_warnings(), [])
        self.assertTrue(self.tf_buffer.can_transform(GLOBAL, MATE_FRAME, rospy.Time(0)))
        began2 = self.now()
        self.publish_own(room(50, 40, (-0.5, -1.0, 0.0), self.rng), began2)
        wait_for(lambda: self.restart_warnings(), 30, "the merger's warning")
        wait_for(lambda: not self.tf_buffer.can_transform(GLOBAL, MATE_FRAME, rospy.Time(0)), 60,
                 "tf listeners losing %s under %s" % (MATE_FRAME, GLOBAL))
        self.assertTrue(self.tf_buffer.can_transform("robot_0/unplaced", MATE_FRAME, rospy.Time(0)))


if __name__ == "__main__":
    if "--before-maps" in sys.argv:
        rostest.rosrun(PKG, "merger_restart_before_maps", MergerRestartBeforeMaps)
    else:
        rostest.rosrun(PKG, "merger_slam_restart", MergerRestart)
