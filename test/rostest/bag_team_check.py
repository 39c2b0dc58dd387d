#!/usr/bin/env python3
"""rostest client for a team mission from a split real-data log (launch/team_bag.launch).

Waits (sim time from rosbag play --clock --keep-alive) until every robot has accepted
a transform for every teammate and published a global map after that, or until the
bags ended ``~settle`` seconds ago; then checks every accepted transform against the
truth file of ``carmen_to_bag --split`` (pose of b's map frame in a's, within
``~tol_m`` and ``~tol_deg``) and that the global maps hold the teammates' areas.

Parameters (private): ~truth (OUT.truth.yaml), ~settle [s], ~tol_m, ~tol_deg,
~wall_timeout [s].
"""

import json
import math
import threading
import unittest

import numpy as np
import rospy
import rostest
import yaml
from nav_msgs.msg import OccupancyGrid
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from mrslam.geometry import between
from rostest_util import wait_for  # noqa: E402 (this folder is on sys.path)


def known_area(msg):
    d = np.asarray(msg.data, np.int8)
    return np.count_nonzero(d >= 0) * msg.info.resolution ** 2


class BagTeamCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("bag_team_check")
        with open(rospy.get_param("~truth")) as f:
            cls.truth = yaml.safe_load(f)
        cls.robots = list(cls.truth["segments"])
        cls.tol_m = float(rospy.get_param("~tol_m", 0.3))
        cls.tol_deg = float(rospy.get_param("~tol_deg", 3.0))
        settle = float(rospy.get_param("~settle", 90.0))
        bag_end = max(s["bag_time"][1] for s in cls.truth["segments"].values())
        cls.lock = threading.Lock()
        cls.align, cls.maps, cls.globals, cls.accepted_at = {}, {}, {}, {}
        cls.clock = [0.0]
        for p in cls.robots:
            rospy.Subscriber("/%s/merger/alignments" % p, String, cls._on_align, p)
            rospy.Subscriber("/%s/map" % p, OccupancyGrid, cls._on_map, (cls.maps, p), queue_size=1)
            rospy.Subscriber("/%s/global_map" % p, OccupancyGrid, cls._on_map, (cls.globals, p), queue_size=1)
        rospy.Subscriber("/clock", Clock, lambda m: cls.clock.__setitem__(0, m.clock.to_sec()), queue_size=1)
        wait_for(lambda: cls._all_merged() or cls.clock[0] >= bag_end + settle,
                 float(rospy.get_param("~wall_timeout", 400.0)),
                 "accepted transforms and global maps, or bag time %.0f" % (bag_end + settle))

    @classmethod
    def _on_align(cls, msg, p):
        d = json.loads(msg.data)
        with cls.lock:
            cls.align[p] = d
            for mate, v in d.items():
                if v.get("accepted") and (p, mate) not in cls.accepted_at:
                    cls.accepted_at[(p, mate)] = cls.clock[0]

    @classmethod
    def _on_map(cls, msg, args):
        with cls.lock:
            args[0][args[1]] = (cls.clock[0], msg)

    @classmethod
    def _all_merged(cls):
        with cls.lock:
            for p in cls.robots:
                for q in cls.robots:
                    if q == p:
                        continue
                    t = cls.accepted_at.get((p, q))
                    if t is None or p not in cls.globals or cls.globals[p][0] <= t + 1.0:
                        return False
            return True

    def test_transforms_within_tolerance_of_truth(self):
        lines, bad = [], []
        for p in self.robots:
            for q in self.robots:
                if q == p:
                    continue
                v = self.align.get(p, {}).get(q) or {}
                if not v.get("accepted"):
                    bad.append("%s has no accepted transform for %s (last: %s)" % (p, q, v.get("last_reason")))
                    continue
                e = between(self.truth["pairs"]["%s->%s" % (p, q)], v["accepted"])
                em, ed = math.hypot(e[0], e[1]), abs(math.degrees(e[2]))
                lines.append("%s->%s %.3f m %.2f deg" % (p, q, em, ed))
                if em > self.tol_m or ed > self.tol_deg:
                    bad.append("%s->%s off the truth by %.3f m, %.2f deg" % (p, q, em, ed))
        rospy.loginfo("bag_team_check: %s", "; ".join(lines))
        print("accepted transforms vs truth: %s" % "; ".join(lines))
        self.assertFalse(bad, "; ".join(bad + lines))

    def test_global_maps_hold_the_teammates_areas(self):
        for p in self.robots:
            self.assertIn(p, self.globals, "%s published no global map" % p)
            g = self.globals[p][1]
            self.assertEqual(g.header.frame_id, p + "/Global_map")
            area = known_area(g)
            # the merged map holds the own map and every teammate's (up to re-rendering at the
            # merger's resolution), i.e. it is not just the own map republished
            for q in self.robots:
                if q in self.maps:
                    self.assertGreater(area, 0.95 * known_area(self.maps[q][1]),
                                       "%s: global map %.0f m^2, %s's map %.0f m^2"
                                       % (p, area, q, known_area(self.maps[q][1])))
            self.assertGreater(area, known_area(self.maps[p][1]), "%s: the global map adds nothing" % p)


if __name__ == "__main__":
    rostest.rosrun("mrslam", "bag_team_check", BagTeamCheck)
