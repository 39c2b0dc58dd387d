#!/usr/bin/env python3
"""rostest client for whole simulated team missions (issues 5 and 6).

Records, for every robot in ``~robots``: its ground-truth trajectory, every
5th raw scan, its own ``map`` and ``global_map``, the merger's
``~alignments`` and the filter's ``scan_filtered``; then plays the scenario
``~scenario`` and checks it against the simulator's ground truth
(:mod:`mrslam.metrics`). Everything waits on conditions in sim time; each
wait has a wall-clock bound (``~wall_timeout`` in total).

Scenarios on a world with hold waypoints (``worlds/park_in_view``):

* ``filter``: both robots explore and hold; once ``~observer`` (robot_0) has
  accepted a transform for ``~parker`` (robot_1), the parker is released,
  parks in the observer's view for 30 s and holds; then the observer drives
  towards it and holds. ``~expect_footprint``
  false (filter on): the observer's map has no occupied cell on the parker's
  body; true (``filter:=false``): it has.
* ``kill``: as ``filter`` up to the accepted transform; then the parker
  dies: the simulator switches it off (``/sim/power_off``: it stops, its
  sensors and radio fall silent) and every node of its stack is killed
  (SIGKILL); only the observer is released. The
  observer finishes its route, its nodes stay alive, its map keeps updating
  and its global map keeps what the parker had contributed, also after the
  robot table has declared the parker departed.
* ``faults``: the whole ``filter`` scenario with the simulator injecting NaN
  and +inf readings (``/sim/laser_nan_ratio``, ``laser_inf_ratio``): every
  node keeps running and the maps stay accurate.

On worlds without holds, ``e2e``: the mission runs until ``/sim/mission_done``
plus ``~settle`` sim seconds, and on (the robots parked, exchanging) until every
``~require_merged`` pair has an accepted transform or ``~settle_max`` sim
seconds after mission_done (default ``~settle``); then every robot's global map must cover
``~min_coverage`` of the free space the team observed, with occupied
precision and recall (within one cell) of at least ``~min_precision`` /
``~min_recall``; every accepted transform within ``~max_error_m`` and
``~max_error_deg`` of the truth; ``~require_merged`` pairs must have
accepted transforms; no teammate footprint in any global map.
"""

import json
import math
import os
import signal
import threading
import time
import unittest
import xmlrpc.client

import numpy as np
import rosgraph.masterapi
import rospy
import rostest
from geometry_msgs.msg import PoseArray, PoseStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import LaserScan
from std_msgs.msg import String

from mrslam import geometry, metrics
from mrslam.msg import Team
from mrslam.nodes.rosconv import OccupancyGridNp, grid_from_msg, quaternion_to_yaw
from mrslam.sim import load_world
from rostest_util import wait_for  # noqa: E402 (this folder is on sys.path)

PKG = "mrslam"
NODES = ("robot_table", "map_exchange", "filter", "slam", "merger")


class Recorder:
    def __init__(self, robots, scan_every=5):
        self.robots = robots
        self.lock = threading.Lock()
        self.clock = 0.0
        self.paths = {p: [] for p in robots}          # (t, x, y, th) ground truth
        self.scans = {p: [] for p in robots}          # every scan_every-th raw scan
        self.maps, self.globals = {}, {}              # p -> (receipt sim time, Grid)
        self.mate_maps = {}                           # (p, q) -> (receipt sim time, q's map p received)
        self.map_count = {p: 0 for p in robots}
        self.align = {p: {} for p in robots}          # p -> the merger's JSON
        self.nan_filtered = {p: [] for p in robots}   # (t, beams the filter set to NaN)
        self.raw_nan = {p: 0 for p in robots}         # NaN beams in the raw scans
        self.raw_inf = {p: 0 for p in robots}
        self.raw_beams = {p: 0 for p in robots}
        self.holding = []
        self.mates_seen = {p: -1.0 for p in robots}   # last sim time the filter placed teammates
        self.mate_pose = {}                           # (p, q) -> stamp of q's last pose p received
        self.discovered = {}                          # (p, q) -> q discovered in p's robot table
        self.done = False
        self.scan_every = scan_every
        self._n = {p: 0 for p in robots}
        self._raw_nan_by_stamp = {p: {} for p in robots}
        self.subs = [rospy.Subscriber("/clock", Clock, self._on_clock, queue_size=10),
                     rospy.Subscriber("/sim/holding", String, self._on_holding, queue_size=10),
                     rospy.Subscriber("/sim/mission_done", rospy.AnyMsg, self._on_done, queue_size=1)]
        for p in robots:
            self.subs += [
                rospy.Subscriber("/%s/base_pose_ground_truth" % p, Odometry, self._on_truth, p,
                                 queue_size=100),
                rospy.Subscriber("/%s/base_scan" % p, LaserScan, self._on_scan, p, queue_size=20),
                rospy.Subscriber("/%s/scan_filtered" % p, LaserScan, self._on_filtered, p,
                                 queue_size=20),
                rospy.Subscriber("/%s/map" % p, OccupancyGridNp, self._on_map, (self.maps, p),
                                 queue_size=2),
                rospy.Subscriber("/%s/global_map" % p, OccupancyGridNp, self._on_map,
                                 (self.globals, p), queue_size=2),
                rospy.Subscriber("/%s/merger/alignments" % p, String, self._on_align, p, queue_size=5),
                rospy.Subscriber("/%s/teammate_poses" % p, PoseArray, self._on_mates, p, queue_size=5),
                rospy.Subscriber("/%s/team" % p, Team, self._on_team, p, queue_size=5)]
            for q in robots:
                if q != p:    # the teammate poses map_exchange forwards (what the filter uses)
                    self.subs.append(rospy.Subscriber("/%s/%s/pose" % (p, q), PoseStamped, self._on_mate_pose,
                                                      (p, q), queue_size=5))
                    self.subs.append(rospy.Subscriber("/%s/%s/map" % (p, q), OccupancyGridNp, self._on_map,
                                                      (self.mate_maps, (p, q)), queue_size=2))

    def _on_clock(self, msg):
        self.clock = msg.clock.to_sec()

    def _on_holding(self, msg):
        self.holding = json.loads(msg.data)

    def _on_done(self, _msg):
        self.done = True

    def _on_truth(self, msg, p):
        q = msg.pose.pose
        with self.lock:
            self.paths[p].append((msg.header.stamp.to_sec(), q.position.x, q.position.y,
                                  quaternion_to_yaw(q.orientation)))

    def _on_scan(self, msg, p):
        r = np.asarray(msg.ranges, float)
        with self.lock:
            self.raw_beams[p] += r.size
            nn = int(np.isnan(r).sum())
            self.raw_nan[p] += nn
            self.raw_inf[p] += int(np.isposinf(r).sum())
            st = msg.header.stamp.to_nsec()
            self._raw_nan_by_stamp[p][st] = nn
            if len(self._raw_nan_by_stamp[p]) > 200:
                self._raw_nan_by_stamp[p].pop(next(iter(self._raw_nan_by_stamp[p])))
            self._n[p] += 1
            if self._n[p] % self.scan_every == 0:
                self.scans[p].append(msg)

    def _on_filtered(self, msg, p):
        r = np.asarray(msg.ranges, float)
        with self.lock:
            raw = self._raw_nan_by_stamp[p].get(msg.header.stamp.to_nsec())
            if raw is not None:
                self.nan_filtered[p].append((msg.header.stamp.to_sec(), int(np.isnan(r).sum()) - raw))

    def _on_map(self, msg, args):
        store, p = args
        try:
            g = grid_from_msg(msg)
        except ValueError:
            return
        with self.lock:
            store[p] = (self.clock, g)
            if store is self.maps:
                self.map_count[p] += 1

    def _on_team(self, msg, p):
        for rs in msg.robots:
            self.discovered[(p, rs.prefix)] = bool(rs.discovered)

    def _on_mate_pose(self, msg, pq):
        self.mate_pose[pq] = msg.header.stamp.to_sec()

    def _on_mates(self, msg, p):
        if msg.poses:
            self.mates_seen[p] = msg.header.stamp.to_sec()

    def _on_align(self, msg, p):
        with self.lock:
            self.align[p] = json.loads(msg.data)

    def accepted(self, p, q):
        with self.lock:
            a = self.align[p].get(q) or {}
        return a.get("accepted")

    def path_since(self, p, t0, every=10):
        with self.lock:
            return [(x, y) for t, x, y, _ in self.paths[p][::every] if t >= t0]


class MissionCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.world = load_world(rospy.get_param("~world"))
        cls.robots = rospy.get_param("~robots")
        cls.scenario = rospy.get_param("~scenario")
        cls.observer = rospy.get_param("~observer", "robot_0")
        cls.parker = rospy.get_param("~parker", "robot_1")
        cls.wall_timeout = float(rospy.get_param("~wall_timeout", 500.0))
        cls.t_wall0 = time.monotonic()
        cls.rec = Recorder(cls.robots)
        cls.release_pub = rospy.Publisher("/sim/release", String, queue_size=5)
        cls.power_off_pub = rospy.Publisher("/sim/power_off", String, queue_size=5, latch=True)
        cls.facts = {}
        try:
            getattr(cls, "_play_" + cls.scenario)()
            cls._save_maps(rospy.get_param("~save_dir", ""))
        finally:
            cls.facts["wall_s"] = round(time.monotonic() - cls.t_wall0, 1)
            cls.facts["sim_s"] = round(cls.rec.clock, 1)
            rospy.loginfo("mission_check %s: %s", cls.scenario, json.dumps(cls.facts, sort_keys=True))
            print("mission_check %s: %s" % (cls.scenario, json.dumps(cls.facts, sort_keys=True)),
                  flush=True)

    # ------------------------------------------------------------ helpers
    @classmethod
    def _save_maps(cls, out):
        """The last own and global map of every robot as map_server files in ``out`` (if set)."""
        if not out:
            return
        from mrslam import mapio
        os.makedirs(out, exist_ok=True)
        with cls.rec.lock:
            items = [(p + "_map", g) for p, (_, g) in cls.rec.maps.items()]
            items += [(p + "_global_map", g) for p, (_, g) in cls.rec.globals.items()]
        for name, g in items:
            mapio.save_map(g, os.path.join(out, name + ".yaml"))

    @classmethod
    def _left(cls):
        return max(1.0, cls.wall_timeout - (time.monotonic() - cls.t_wall0))

    @classmethod
    def _wait(cls, cond, what):
        wait_for(cond, cls._left(), what)

    @classmethod
    def _release(cls, p):
        """Release p from its hold and wait until the simulator saw it leave."""
        cls.release_pub.publish(String(data=p))
        t0 = time.monotonic()
        while p in cls.rec.holding:
            if time.monotonic() - t0 > 5.0:     # a lost message: publish again
                cls.release_pub.publish(String(data=p))
                t0 = time.monotonic()
            if time.monotonic() - cls.t_wall0 > cls.wall_timeout:
                raise AssertionError("%s was never released" % p)
            time.sleep(0.05)

    @classmethod
    def _wait_map_after(cls, p, t):
        """Wait for a map of p received at sim time >= t (the maps it publishes every 2 s)."""
        cls._wait(lambda: p in cls.rec.maps and cls.rec.maps[p][0] >= t, "a map of %s after t = %.1f" % (p, t))

    @classmethod
    def _rendezvous(cls):
        """Both hold, and the observer has accepted a transform for the parker."""
        obs, park = cls.observer, cls.parker
        cls.release_pub.get_num_connections()
        cls._wait(lambda: obs in cls.rec.holding and park in cls.rec.holding,
                  "both robots at their first hold")
        cls.facts["t_hold"] = round(cls.rec.clock, 1)
        cls._wait(lambda: cls.rec.accepted(obs, park) is not None,
                  "%s accepting a transform for %s" % (obs, park))
        cls.facts["t_accepted"] = round(cls.rec.clock, 1)
        with cls.rec.lock:
            known = bool((cls.rec.align[obs].get(park) or {}).get("known"))
        if known:   # ~known_start_poses of the launch file must be the world file's start poses
            et, er = cls._error(obs, park)
            if et > 1e-3 or er > 1e-3:
                raise AssertionError("~known_start_poses disagree with %s's start poses (%.3f m, %.2f deg)"
                                     % (cls.world.path if hasattr(cls.world, "path") else "the world", et, er))
        # the teammate's pose reaches the observer (once the radio link is up), so that the filter,
        # if on, knows where it is
        cls._wait(lambda: cls.rec.mate_pose.get((obs, park), -1.0) >= cls.rec.clock - 2.0,
                  "%s receiving %s's pose" % (obs, park))
        cls.facts["t_filter_ready"] = round(cls.rec.clock, 1)

    @classmethod
    def _park(cls):
        obs, park = cls.observer, cls.parker
        cls._release(park)
        cls.t_release = cls.rec.clock
        cls.facts["t_release"] = round(cls.t_release, 1)
        cls._wait(lambda: park in cls.rec.holding, "%s parked in front of %s" % (park, obs))
        cls.facts["t_parked"] = round(cls.rec.clock, 1)
        # the observer drives towards it (a moving robot's SLAM integrates scans more often)
        cls._release(obs)
        cls._wait(lambda: obs in cls.rec.holding, "%s approaching %s" % (obs, park))
        cls.t_end = cls.rec.clock
        cls.facts["t_approached"] = round(cls.t_end, 1)
        cls._wait_map_after(obs, cls.t_end + 3.0)

    @classmethod
    def _observed(cls):
        items = []
        with cls.rec.lock:
            for p in cls.robots:
                path = np.array(cls.rec.paths[p])
                if len(path) == 0:
                    continue
                lx, ly, lth = cls.world.robot(p).laser.pose
                for s in cls.rec.scans[p]:
                    i = int(np.argmin(np.abs(path[:, 0] - s.header.stamp.to_sec())))
                    _, x, y, th = path[i]
                    ang = th + lth + s.angle_min + s.angle_increment * np.arange(len(s.ranges))
                    r = np.asarray(s.ranges, float)  # NaN / -inf observe nothing (observed_from_scans)
                    items.append((x + math.cos(th) * lx - math.sin(th) * ly,
                                  y + math.sin(th) * lx + math.cos(th) * ly, ang, r, s.range_max))
        return metrics.observed_from_scans(cls.world.grid, items)

    @classmethod
    def _scores(cls, p, grid, mates_since=None, observed=(None, None)):
        start = cls.world.robot(p).start
        mates = []
        for q in cls.robots:
            if q != p:
                mates.append((cls.world.robot(q).radius,
                              cls.rec.path_since(q, mates_since if mates_since is not None else -1.0)))
        return metrics.map_scores(cls.world.grid, grid, start, observed[0], observed[1], tol=1,
                                  teammate_paths=mates)

    # ------------------------------------------------------------ scenarios
    @classmethod
    def _play_filter(cls):
        cls._rendezvous()
        cls._park()
        obs, park = cls.observer, cls.parker
        _, g = cls.rec.maps[obs]
        with cls.rec.lock:
            _, x, y, _ = cls.rec.paths[park][-1]
        s = metrics.map_scores(cls.world.grid, g, cls.world.robot(obs).start, tol=1,
                               teammate_paths=[(cls.world.robot(park).radius, [(x, y)])])
        cls.footprint = s["footprint_cells"]
        cls.facts["footprint_cells_parked"] = cls.footprint
        cls.facts["footprint_cells_whole_mission"] = cls._scores(obs, g)["footprint_cells"]
        with cls.rec.lock:
            cls.filtered_after = sum(n for t, n in cls.rec.nan_filtered[obs] if t >= cls.t_release)
        cls.facts["beams_filtered_after_release"] = cls.filtered_after
        cls.facts["occ_precision"] = round(s["occ_precision"], 3)
        cls.quality = {}
        for p in cls.robots:
            q = cls._scores(p, cls.rec.maps[p][1])
            cls.quality[p] = {k: round(v, 4) for k, v in q.items() if k != "footprint_cells"}
        cls.facts["maps"] = cls.quality
        cls.facts["maps_tol3"] = {p: {k: round(v, 4) for k, v in metrics.map_scores(
            cls.world.grid, cls.rec.maps[p][1], cls.world.robot(p).start, tol=3).items()
            if k in ("occ_precision", "free_outside")} for p in cls.robots}
        with cls.rec.lock:
            cls.facts["raw_beams_nan_inf"] = [sum(cls.rec.raw_beams.values()), sum(cls.rec.raw_nan.values()),
                                              sum(cls.rec.raw_inf.values())]
        cls.facts["transform_error"] = [round(v, 3) for v in cls._error(obs, park)]

    _play_faults = _play_filter

    @classmethod
    def _error(cls, p, q):
        a = cls.rec.accepted(p, q)
        truth = geometry.between(cls.world.robot(p).start, cls.world.robot(q).start)
        return metrics.transform_error(tuple(a), truth)

    @classmethod
    def _error_at_meeting(cls, p, q):
        """Translation error [m] of p's accepted transform for q where q ended (its last true
        position, in q's map frame, placed by the accepted and by the true transform)."""
        a = cls.rec.accepted(p, q)
        start_q = cls.world.robot(q).start
        truth = geometry.between(cls.world.robot(p).start, start_q)
        with cls.rec.lock:
            _, x, y, th = cls.rec.paths[q][-1]
        m = geometry.between(start_q, (x, y, th))
        est, tru = geometry.compose(tuple(a), m), geometry.compose(truth, m)
        return math.hypot(est[0] - tru[0], est[1] - tru[1])

    @classmethod
    def _play_kill(cls):
        cls._rendezvous()
        obs, park = cls.observer, cls.parker
        # what the observer's global map holds when its teammate dies
        cls._wait(lambda: (obs, park) in cls.rec.mate_maps, "%s receiving a map of %s" % (obs, park))
        t_map = max(cls.rec.mate_maps[(obs, park)][0], cls.facts["t_accepted"])
        cls._wait(lambda: obs in cls.rec.globals and cls.rec.globals[obs][0] >= t_map + 3,
                  "%s's global map with %s merged" % (obs, park))
        cls.global_before = cls.rec.globals[obs][1]
        cls.maps_before = cls.rec.map_count[obs]
        # the robot dies: switched off in the simulator (stops, sensors and radio silent) and
        # every node of its stack killed with SIGKILL
        cls.power_off_pub.publish(String(data=park))
        cls.killed = cls._kill_robot(park)
        cls.t_kill = cls.rec.clock
        cls.facts["t_kill"] = round(cls.t_kill, 1)
        cls.facts["killed"] = cls.killed
        for leg in ("the next hold", "the end of its route"):
            cls._release(obs)
            cls._wait(lambda: obs in cls.rec.holding, "%s reaching %s" % (obs, leg))
        cls.facts["t_finished"] = round(cls.rec.clock, 1)
        # the teammate's departure (robot table hold time) must not take its contribution away
        cls._wait(lambda: cls.rec.discovered.get((obs, park)) is False, "%s departing from %s's robot table"
                  % (park, obs))
        cls.facts["t_departed"] = round(cls.rec.clock, 1)
        cls._wait(lambda: cls.rec.clock >= cls.facts["t_departed"] + 5.0, "5 s past the departure")
        cls._wait_map_after(obs, cls.rec.clock)
        cls._wait(lambda: cls.rec.globals[obs][0] >= cls.rec.clock - 3.0, "a fresh global map")
        cls.global_after = cls.rec.globals[obs][1]
        # what the observer has of the dead teammate: its last map, placed by the accepted transform
        _, last = cls.rec.mate_maps[(obs, park)]
        pose = cls.rec.accepted(obs, park)
        theirs = metrics.resample_to(last, pose, cls.global_after).data >= 0
        cls.kept_theirs = float((cls.global_after.data[theirs] >= 0).mean()) if theirs.any() else 0.0
        cls.facts["teammate_cells"] = int(theirs.sum())
        cls.facts["teammate_cells_kept"] = round(cls.kept_theirs, 4)
        n_before = int((cls.global_before.data >= 0).sum())
        n_after = int((cls.global_after.data >= 0).sum())
        cls.facts["global_known_cells"] = [n_before, n_after]
        cls.facts["maps_after_kill"] = cls.rec.map_count[obs] - cls.maps_before

    @classmethod
    def _kill_robot(cls, p):
        master = rosgraph.masterapi.Master("/mission_check")
        killed = []
        for n in NODES:
            name = "/%s/%s" % (p, n)
            uri = master.lookupNode(name)
            _, _, pid = xmlrpc.client.ServerProxy(uri).getPid("/mission_check")
            os.kill(pid, signal.SIGKILL)
            killed.append(name)
        return killed

    @classmethod
    def _play_e2e(cls):
        settle = float(rospy.get_param("~settle", 40.0))
        cls._wait(lambda: cls.rec.done, "/sim/mission_done")
        cls.facts["t_done"] = round(cls.rec.clock, 1)
        settle_max = max(settle, float(rospy.get_param("~settle_max", settle)))
        t_end, t_max = cls.rec.clock + settle, cls.rec.clock + settle_max
        cls._wait(lambda: cls.rec.clock >= t_end, "%.0f s of settling" % settle)
        pairs = [tuple(pq) for pq in rospy.get_param("~require_merged", [])]
        cls._wait(lambda: cls.rec.clock >= t_max or all(cls.rec.accepted(p, q) is not None for p, q in pairs),
                  "the required merges (at most %.0f s after the mission)" % settle_max)
        cls.facts["t_settled"] = round(cls.rec.clock, 1)
        if cls.rec.clock < t_max:      # merged early: let the mergers re-render their global maps
            t_render = cls.rec.clock + 6.0
            cls._wait(lambda: cls.rec.clock >= t_render, "the global maps after the last merge")
        for p in cls.robots:
            cls._wait(lambda: p in cls.rec.globals, "a global map of %s" % p)
        obs = cls._observed()
        cls.e2e = {}
        for p in cls.robots:
            s = cls._scores(p, cls.rec.globals[p][1], observed=obs)
            tr = {}
            for q in cls.robots:
                if q != p and cls.rec.accepted(p, q) is not None:
                    tr[q] = [round(v, 3) for v in cls._error(p, q) + (cls._error_at_meeting(p, q),)]
            s = {k: (round(v, 3) if isinstance(v, float) else v) for k, v in s.items()}
            s["transforms"] = tr
            cls.e2e[p] = s
        cls.facts["robots"] = cls.e2e

    # --------------------------------------------------------------- tests
    def test_filter_footprint(self):
        """With the filter no footprint of the parked teammate; without, one (seed Fig. 4.2d)."""
        expect = bool(rospy.get_param("~expect_footprint", False))
        if expect:
            # at least one cell of the observer's map (counted on the finer world lattice)
            g = self.rec.maps[self.observer][1]
            one_cell = int(math.ceil((g.resolution / self.world.grid.resolution) ** 2))
            self.assertGreaterEqual(self.footprint, one_cell, "filter off: the parked teammate should "
                                    "leave a footprint in the observer's map (%d world cells < %d)"
                                    % (self.footprint, one_cell))
            self.assertEqual(self.filtered_after, 0, "filter off, yet beams were set to NaN")
        else:
            self.assertEqual(self.footprint, 0, "filter on: %d occupied cells on the teammate's body"
                             % self.footprint)
            self.assertGreater(self.filtered_after, 0, "the filter never removed a beam")

    def test_maps_not_corrupted(self):
        """Laser faults: every node survives, SLAM keeps mapping, the maps stay sane.

        Sanity bounds, not accuracy targets (SLAM drift in the simulator alone moves walls by a
        few cells; fault-free runs of this mission measured 84-100 %): occupied cells within 3
        cells of a world wall >= 75 %, and at most 5 % of
        the free cells farther than 4 cells from the world's free space (inside obstacles or
        beyond the outer walls: what beams through walls leave). A map wrecked by NaN/inf
        (a lost pose, rays through every wall) fails both.
        """
        self._assert_alive(self.robots)
        with self.rec.lock:
            n = sum(self.rec.raw_beams.values())
            nan = sum(self.rec.raw_nan.values())
            inf = sum(self.rec.raw_inf.values())
        self.assertGreater(nan, 0.01 * n, "the simulator injected no NaN readings")
        self.assertGreater(inf, 0.01 * n, "no +inf readings")
        for p in self.robots:
            self.assertGreater(self.rec.map_count[p], 20, "%s published only %d maps" % (p, self.rec.map_count[p]))
            s = metrics.map_scores(self.world.grid, self.rec.maps[p][1], self.world.robot(p).start, tol=3)
            self.assertGreaterEqual(s["occ_precision"], 0.75, "%s: %s" % (p, s))
            self.assertLessEqual(s["free_outside"], 0.05, "%s: %s" % (p, s))

    def test_survivor_keeps_running_and_keeps_its_map(self):
        obs, park = self.observer, self.parker
        self._assert_alive([obs])
        master = rosgraph.masterapi.Master("/mission_check")
        for n in self.killed:
            with self.assertRaises(Exception, msg="%s still registered and alive" % n):
                uri = master.lookupNode(n)
                xmlrpc.client.ServerProxy(uri).getPid("/mission_check")
        self.assertGreater(self.rec.map_count[obs], self.maps_before + 3, "the survivor's map stopped")
        # the global map still knows everything the dead teammate had sent, and has not shrunk
        n_before, n_after = self.facts["global_known_cells"]
        self.assertGreater(self.facts["teammate_cells"], 1000, "the teammate contributed nothing before dying")
        self.assertGreaterEqual(self.kept_theirs, 0.99, "global map forgot the dead teammate's part")
        self.assertGreaterEqual(n_after, n_before, "global map shrank after the teammate died")
        self.assertIsNotNone(self.rec.accepted(obs, park))

    def test_e2e_global_maps(self):
        cov = float(rospy.get_param("~min_coverage", 0.9))
        prec = float(rospy.get_param("~min_precision", 0.9))
        rec = float(rospy.get_param("~min_recall", 0.9))
        emax = float(rospy.get_param("~max_error_m", 0.1))
        dmax = float(rospy.get_param("~max_error_deg", 1.0))
        # where the translation error is judged: at the teammate's map origin (its start), or
        # where the teammate ended (for robots that start far apart, the origin error is mostly
        # the small rotation error times the distance between the starts)
        at_meeting = rospy.get_param("~error_at", "origin") == "meeting"
        fails = []
        for p, s in sorted(self.e2e.items()):
            if s["coverage"] < cov:
                fails.append("%s coverage %.3f < %.2f" % (p, s["coverage"], cov))
            if s["occ_precision"] < prec:
                fails.append("%s occ precision %.3f < %.2f" % (p, s["occ_precision"], prec))
            if s["occ_recall"] < rec:
                fails.append("%s occ recall %.3f < %.2f" % (p, s["occ_recall"], rec))
            if s["footprint_cells"] > 0:
                fails.append("%s teammate footprint %d cells" % (p, s["footprint_cells"]))
            for q, (et, er, em) in s["transforms"].items():
                if at_meeting:
                    if em > emax or er > dmax:
                        fails.append("%s->%s transform error %.3f m where %s ended, %.2f deg" % (p, q, em, q, er))
                elif et > emax or er > dmax:
                    fails.append("%s->%s transform error %.3f m %.2f deg" % (p, q, et, er))
        for pair in rospy.get_param("~require_merged", []):
            p, q = pair
            if q not in self.e2e[p]["transforms"]:
                fails.append("%s has no accepted transform for %s" % (p, q))
        self.assertFalse(fails, "; ".join(fails))

    def _assert_alive(self, robots):
        master = rosgraph.masterapi.Master("/mission_check")
        for p in robots:
            for n in NODES:
                uri = master.lookupNode("/%s/%s" % (p, n))
                code, _, _ = xmlrpc.client.ServerProxy(uri).getPid("/mission_check")
                self.assertEqual(code, 1, "/%s/%s does not answer" % (p, n))


# the checks of each scenario (the others do not apply to it)
SCENARIO_TESTS = {"filter": ["test_filter_footprint"],
                  "faults": ["test_filter_footprint", "test_maps_not_corrupted"],
                  "kill": ["test_survivor_keeps_running_and_keeps_its_map"],
                  "e2e": ["test_e2e_global_maps"]}


def main():
    rospy.init_node("mission_check")
    scenario = rospy.get_param("~scenario")
    if scenario not in SCENARIO_TESTS:
        raise SystemExit("mission_check: unknown ~scenario %r (have %s)" % (scenario, ", ".join(SCENARIO_TESTS)))
    keep = set(SCENARIO_TESTS[scenario])
    hidden = {k: None for k in vars(MissionCheck) if k.startswith("test_") and k not in keep}
    rostest.rosrun(PKG, "mission_check", type("MissionCheck_" + scenario, (MissionCheck,), hidden))


if __name__ == "__main__":
    main()
