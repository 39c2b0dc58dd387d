#!/usr/bin/env python3
"""rostest client for the team layer on one master (issue 4).

Watches every robot's ``team``, ``exchange/packets`` and own ``map``, every
teammate map/pose topic ``/robot_i/robot_j/{map,pose}``, ``/rosout`` and
(every 0.5 s wall) the master's publisher/subscriber lists, until sim time
``~check_until``; then checks the rules of the exchange. Parameters: ``~robots``
(prefixes), ``~absent`` (a robot-table entry that never shows up), ``~leaver``
(the robot that comes and goes), ``~threshold`` [%], ``~exchange_timeout`` [s],
``~relayer`` (the robot whose stand-in publishes ``contributions`` to relay).
"""

import re
import threading
import time
import unittest

import numpy as np
import rosgraph.masterapi
import rospy
import rostest
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock, Log

from mrslam import exchange
from mrslam.msg import MapAck, MapPacket, Team
from mrslam.nodes.rosconv import (contributions_from_msg, grid_from_msg, MapContributionsNp,
                                  OccupancyGridNp)
from rostest_util import wait_for  # noqa: E402 (this folder is on sys.path)

PKG = "mrslam"
# [s sim] every node follows /clock on its own: under load one node's clock can lag another's
# by a few ticks, so stamps of different nodes are compared with this tolerance
TOL = 1.0


class TeamCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("team_check")
        cls.robots = rospy.get_param("~robots")
        cls.absent = rospy.get_param("~absent")
        cls.leaver = rospy.get_param("~leaver")
        cls.threshold = float(rospy.get_param("~threshold", 80.0))
        cls.timeout = float(rospy.get_param("~exchange_timeout", 10.0))
        cls.until = float(rospy.get_param("~check_until", 110.0))
        cls.lock = threading.Lock()
        cls.team = {p: [] for p in cls.robots}           # p -> [(stamp, {prefix: RobotState})]
        cls.packets = []                                  # (stamp, sender, receiver, seq, kind, info)
        cls.placements = []                               # the same, of placement packets
        cls.own = {p: {} for p in cls.robots}            # p -> {crc: Grid} of its own maps
        cls.relayer = rospy.get_param("~relayer", "")
        cls.offered = []                                  # (sim t, [Contribution]) the relayer's
        cls.relayed = {}                                  # receiver -> [(sim t, [Contribution])]
        cls.relayed_placements = {}                       # receiver -> [(sim t, [Contribution])]
        cls.got = {}                                      # (i, j) -> [(stamp, Grid)]
        cls.poses = {}                                    # (i, j) -> count
        cls.logs = []                                     # (node name, text)
        cls.snaps = []                                    # (sim t, {topic: pubs}, {topic: subs})
        cls.clock = [0.0]
        cls.subs = []
        for p in cls.robots:
            cls.subs.append(rospy.Subscriber("/%s/team" % p, Team, cls._on_team, p, queue_size=50))
            cls.subs.append(rospy.Subscriber("/%s/exchange/packets" % p, MapPacket, cls._on_packet,
                                             queue_size=50))
            cls.subs.append(rospy.Subscriber("/%s/map" % p, OccupancyGridNp, cls._on_own, p,
                                             queue_size=50))
            for q in cls.robots:
                if q != p:
                    cls.subs.append(rospy.Subscriber("/%s/%s/map" % (p, q), OccupancyGridNp,
                                                     cls._on_got, (p, q), queue_size=50))
                    cls.subs.append(rospy.Subscriber("/%s/%s/pose" % (p, q), PoseStamped,
                                                     cls._on_pose, (p, q), queue_size=50))
        if cls.relayer:
            cls.subs.append(rospy.Subscriber("/%s/contributions" % cls.relayer, MapContributionsNp,
                                             cls._on_offered, queue_size=50))
            for p in cls.robots:
                if p != cls.relayer:
                    cls.subs.append(rospy.Subscriber("/%s/%s/maps" % (p, cls.relayer),
                                                     MapContributionsNp, cls._on_relayed, p,
                                                     queue_size=50))
        cls.subs.append(rospy.Subscriber("/rosout", Log, cls._on_log, queue_size=1000))
        cls.subs.append(rospy.Subscriber("/clock", Clock, cls._on_clock, queue_size=10))
        cls.master = rosgraph.masterapi.Master("/team_check")
        cls._stop = False
        th = threading.Thread(target=cls._snap_loop, daemon=True)
        th.start()
        cls.acks = []
        cls.subs.append(rospy.Subscriber("/%s/exchange/acks" % cls.robots[0], MapAck,
                                         lambda m: cls.acks.append((m.header.stamp.to_sec(), m)),
                                         queue_size=100))
        # hostile input in the middle of the mission, on robot_1's packet topic, to robot_0
        cls.inject_at = float(rospy.get_param("~inject_at", 45.0))
        inject = rospy.Publisher("/%s/exchange/packets" % cls.robots[1], MapPacket, queue_size=10)
        wait_for(lambda: cls.clock[0] >= cls.inject_at, 300, "sim time %.0f s" % cls.inject_at)
        # robot_0 subscribes to robot_1's packets when it discovers robot_1: a packet published
        # before that connection exists would be lost, not rejected
        target = "/%s/map_exchange" % cls.robots[0]
        wait_for(lambda: any(c.endpoint_id == target for c in inject.impl.connections), 120,
                 "%s to subscribe to %s" % (target, inject.resolved_name))
        cls.inject_clock = cls.clock[0]
        good = exchange.encode(exchange.decode(exchange.encode(
            __import__("mrslam.mapio", fromlist=["Grid"]).Grid(np.zeros((20, 20), np.int8), 0.05),
            1)), 1)
        cls.injected = [
            MapPacket(sender=cls.robots[1], receiver=cls.robots[0], seq=900001, kind=0,
                      data=b"garbage, not a map packet" * 4),
            MapPacket(sender=cls.robots[1], receiver=cls.robots[0], seq=900002, kind=0,
                      data=good[:-5]),                                  # truncated payload
            MapPacket(sender="robot_9", receiver=cls.robots[0], seq=1, kind=0, data=good),
            # relays robot_0 must refuse to publish: of its own map, of a robot not in its table
            MapPacket(sender=cls.robots[1], receiver=cls.robots[0], seq=900003, kind=0,
                      data=exchange.encode(exchange.decode(good), 1, source=cls.robots[0],
                                           pose=(1.0, 0.0, 0.0), origin=cls.robots[1])),
            MapPacket(sender=cls.robots[1], receiver=cls.robots[0], seq=900004, kind=0,
                      data=exchange.encode(exchange.decode(good), 1, source="robot_9",
                                           pose=(1.0, 0.0, 0.0), origin=cls.robots[1])),
        ]
        for m in cls.injected:
            m.header.stamp = rospy.Time.now()
            inject.publish(m)
            time.sleep(0.2)
        cls.injected_wall = time.time()
        wait_for(lambda: cls.clock[0] >= cls.until, 500, "sim time %.0f s" % cls.until)
        cls._stop = True
        th.join(5)
        time.sleep(0.5)   # let the last callbacks run

    # ---- collection ------------------------------------------------------------------
    @classmethod
    def _on_clock(cls, msg):
        cls.clock[0] = msg.clock.to_sec()

    @classmethod
    def _on_team(cls, msg, p):
        with cls.lock:
            cls.team[p].append((msg.header.stamp.to_sec(), {r.prefix: r for r in msg.robots}))

    @classmethod
    def _on_packet(cls, msg):
        try:
            info = exchange.info(bytes(msg.data))
            if msg.seq >= 900000 or msg.sender not in cls.robots:
                return                        # what this test injected itself
        except exchange.PacketError:
            return
        with cls.lock:
            (cls.placements if info.kind == exchange.PLACEMENT else cls.packets).append(
                (msg.header.stamp.to_sec(), msg.sender, msg.receiver, msg.seq, msg.kind, info))

    @classmethod
    def _on_own(cls, msg, p):
        g = grid_from_msg(msg)
        with cls.lock:
            cls.own[p][exchange.map_crc(g)] = g

    @classmethod
    def _on_offered(cls, msg):
        with cls.lock:
            cls.offered.append((cls.clock[0], contributions_from_msg(msg)))

    @classmethod
    def _on_relayed(cls, msg, p):
        contribs = contributions_from_msg(msg, placements=True)
        with cls.lock:
            cls.relayed.setdefault(p, []).append((cls.clock[0], [c for c in contribs if c.grid is not None],
                                                  msg.header.frame_id))
            cls.relayed_placements.setdefault(p, []).append(
                (cls.clock[0], [c for c in contribs if c.grid is None]))

    @classmethod
    def _on_got(cls, msg, pq):
        g = grid_from_msg(msg)
        with cls.lock:
            cls.got.setdefault(pq, []).append((msg.header.stamp.to_sec(), g))

    @classmethod
    def _on_pose(cls, msg, pq):
        with cls.lock:
            cls.poses[pq] = cls.poses.get(pq, 0) + 1

    @classmethod
    def _on_log(cls, msg):
        with cls.lock:
            cls.logs.append((msg.name, msg.msg))

    @classmethod
    def _snap_loop(cls):
        while not cls._stop and not rospy.is_shutdown():
            try:
                pubs, subs, _ = cls.master.getSystemState()
                t = cls.clock[0]
                with cls.lock:
                    cls.snaps.append((t, {k: set(v) for k, v in pubs}, {k: set(v) for k, v in subs}))
            except Exception:  # noqa: BLE001 - the master is busy; try again
                pass
            time.sleep(0.5)

    # ---- helpers ---------------------------------------------------------------------
    def team_view(self, observer, t):
        """observer's team table as of sim time t (the last message stamped <= t)."""
        view = None
        for stamp, rows in self.team[observer]:
            if stamp <= t:
                view = rows
        return view

    def good_visits(self, observer, mate):
        """[(t_discovered, t_departed or None)] of the stays of `mate` in which its link was good."""
        visits, start, good = [], None, False
        for stamp, rows in self.team[observer]:
            r = rows.get(mate)
            if r is None:
                continue
            if r.discovered and start is None:
                start, good = stamp, False
            if r.discovered and r.state == 1:
                good = True
            if not r.discovered and start is not None:
                visits.append((start, stamp, good))
                start = None
        if start is not None:
            visits.append((start, None, good))
        return [v[:2] for v in visits if v[2]]

    def first_time(self, observer, mate, cond):
        for stamp, rows in self.team[observer]:
            if mate in rows and cond(rows[mate]):
                return stamp
        return None

    def published_by(self, snap, topic, node):
        return node in snap[1].get(topic, set())

    def subscribed_by(self, snap, topic, node):
        return node in snap[2].get(topic, set())

    def pairs(self):
        return [(a, b) for a in self.robots for b in self.robots if a != b]

    # ---- tests -----------------------------------------------------------------------
    def own_stream(self, s, r):
        """Packets of s's own map that s sent to r."""
        return [p for p in self.packets if p[1] == s and p[2] == r and p[5].source == s]

    def test_every_pair_exchanged_and_maps_arrived(self):
        for s, r in self.pairs():
            n = len(self.own_stream(s, r))
            self.assertGreaterEqual(n, 2, "%s sent %d maps to %s" % (s, n, r))
            self.assertTrue(self.got.get((r, s)), "no map of %s arrived at /%s/%s/map" % (s, r, s))
        # the two robots that stay together keep trading all along
        self.assertGreaterEqual(len(self.own_stream(self.robots[0], self.robots[1])), 5)

    def test_maps_sent_only_while_link_quality_at_or_above_threshold(self):
        checked = 0
        for stamp, s, r, seq, kind, info in self.packets:
            ok = False
            for t in (stamp - TOL, stamp, stamp + TOL):   # the view the node had, +- clock skew
                view = self.team_view(s, t)
                if view and r in view and view[r].state == 1 and view[r].discovered \
                        and view[r].link_quality >= self.threshold:
                    ok = True
            self.assertTrue(ok, "%s sent seq %d to %s at t=%.2f while its table said %s"
                            % (s, seq, r, stamp, self.team_view(s, stamp) and
                               self.team_view(s, stamp).get(r)))
            checked += 1
        self.assertGreater(checked, 10)

    def test_low_link_phase_existed_and_carried_no_maps(self):
        """robot_2 was discovered with a weak link (state 0) for a while before it got close."""
        obs = self.robots[0]
        t_disc = self.first_time(obs, self.leaver, lambda r: r.discovered)
        t_good = self.first_time(obs, self.leaver, lambda r: r.state == 1)
        self.assertIsNotNone(t_disc)
        self.assertIsNotNone(t_good)
        self.assertGreater(t_good - t_disc, 5.0, "no weak-link phase (discovered %.1f, good %.1f)"
                           % (t_disc, t_good))
        weak = [rows[self.leaver].link_quality for st, rows in self.team[obs]
                if t_disc <= st < t_good]
        self.assertTrue(any(0 < q < self.threshold for q in weak), weak)
        early = [p for p in self.packets if p[1] == obs and p[2] == self.leaver
                 and p[0] < t_good - TOL]
        self.assertEqual(early, [])

    def test_never_faster_than_the_exchange_timeout(self):
        for s, r in self.pairs():
            for src in {p[5].source for p in self.packets if p[1] == s and p[2] == r}:
                # one exchange sends each stream (the own map, each relayed map) once
                stamps = sorted(p[0] for p in self.packets if p[1] == s and p[2] == r
                                and p[5].source == src)
                gaps = np.diff(stamps)
                if len(gaps):
                    self.assertGreaterEqual(gaps.min(), self.timeout - 1e-6, "%s -> %s exchanges "
                                            "(%s's map) %.2f s apart" % (s, r, src, gaps.min()))
            all_stamps = np.unique([p[0] for p in self.packets if p[1] == s and p[2] == r])
            if len(all_stamps) > 1:
                self.assertGreaterEqual(np.diff(all_stamps).min(), self.timeout - 1e-6)
            # at the receiver (stamped on arrival) too; a rediscovery republishes the last map
            # (same CRC as the one before it), which is not an exchange
            arrivals, last = [], None
            for t, g in sorted(self.got.get((r, s), []), key=lambda a: a[0]):
                crc = exchange.map_crc(g)
                if crc != last:
                    arrivals.append(t)
                last = crc
            gaps = np.diff(arrivals)
            if len(gaps):
                self.assertGreaterEqual(gaps.min(), self.timeout - 1.0,
                                        "maps of %s reached %s %.2f s apart" % (s, r, gaps.min()))

    def test_each_exchange_logged_with_sequence_and_stamp(self):
        pat = re.compile(r"exchange #(\d+) -> \[(\w+)\] seq (\d+) stamp ([0-9.]+)")
        logged = set()
        for name, text in self.logs:
            m = pat.search(text)
            if m:
                logged.add((name.split("/")[1], m.group(2), int(m.group(3)), m.group(4)))
        for stamp, s, r, seq, kind, info in self.packets:
            self.assertIn((s, r, seq, "%.2f" % stamp), logged,
                          "exchange %s -> %s seq %d at %.2f not logged" % (s, r, seq, stamp))
        received = [t for n, t in self.logs if "received map seq" in t]
        self.assertGreater(len(received), 10)

    def test_reconstruction_bit_identical_to_the_senders_map(self):
        n = 0
        for (r, s), maps in self.got.items():
            for stamp, g in maps:
                crc = exchange.map_crc(g)
                self.assertIn(crc, self.own[s], "a map of %s at %s matches none %s published"
                              % (s, r, s))
                ref = self.own[s][crc]
                np.testing.assert_array_equal(g.data, ref.data)
                self.assertEqual((g.resolution, g.origin), (ref.resolution, ref.origin))
                n += 1
        self.assertGreater(n, 10)
        sent_crcs = {(p[1], p[2], p[5].crc) for p in self.packets if p[5].source == p[1]}
        for (r, s), maps in self.got.items():
            for _, g in maps:
                self.assertIn((s, r, exchange.map_crc(g)), sent_crcs)
        kinds = [p[4] for p in self.packets]
        self.assertIn(exchange.FULL, kinds)
        self.assertGreater(kinds.count(exchange.DELTA), kinds.count(exchange.FULL))

    def test_departed_robot_topics_vanish(self):
        for obs in self.robots:
            if obs == self.leaver:
                continue
            node = "/%s/map_exchange" % obs
            topic = "/%s/%s/map" % (obs, self.leaver)
            visits = self.good_visits(obs, self.leaver)
            self.assertTrue(visits, "%s never had a good link to %s" % (obs, self.leaver))
            t_disc, t_gone = visits[0]
            self.assertIsNotNone(t_gone, "%s never reported %s departed" % (obs, self.leaver))
            self.assertTrue(any("teammate [%s] departed" % self.leaver in txt
                                for n, txt in self.logs if n == "/%s/robot_table" % obs))
            present = [s for s in self.snaps if t_disc + 2 < s[0] < t_gone - 1]
            self.assertTrue(present and all(self.published_by(s, topic, node) for s in present[1:]),
                            "%s was not published while %s was a teammate" % (topic, self.leaver))
            t_back = visits[1][0] if len(visits) > 1 else self.until
            after = [s for s in self.snaps if t_gone + 2 < s[0] < t_back - 1]
            self.assertTrue(after, "no master snapshot after the departure")
            for s in after:
                self.assertFalse(self.published_by(s, topic, node),
                                 "%s still published at t=%.1f" % (topic, s[0]))
                self.assertFalse(self.published_by(s, "/%s/%s/pose" % (obs, self.leaver), node))
                for sub in ("packets", "acks"):
                    self.assertFalse(self.subscribed_by(s, "/%s/exchange/%s" % (self.leaver, sub),
                                                        node))
                self.assertFalse(self.subscribed_by(s, "/%s/pose" % self.leaver, node))
            # the teammate that stayed keeps its topics
            stay = [q for q in self.robots if q not in (obs, self.leaver)][0]
            self.assertTrue(all(self.published_by(s, "/%s/%s/map" % (obs, stay), node) for s in after))

    def test_returning_robot_gets_its_topics_back_and_nothing_known_is_lost(self):
        for obs in self.robots:
            if obs == self.leaver:
                continue
            visits = self.good_visits(obs, self.leaver)
            self.assertGreaterEqual(len(visits), 2, "%s did not rediscover %s: %s"
                                    % (obs, self.leaver, visits))
            (t1, t_gone), (t_back, _) = visits[0], visits[1]
            topic = "/%s/%s/map" % (obs, self.leaver)
            node = "/%s/map_exchange" % obs
            self.assertTrue(any(self.published_by(s, topic, node) for s in self.snaps
                                if s[0] > t_back + 1))
            maps = sorted(self.got[(obs, self.leaver)], key=lambda a: a[0])
            before = [g for t, g in maps if t < t_gone]
            self.assertTrue(before)
            # the first map on the re-created topic is the last one known before the departure,
            # published at the rediscovery (latched), before any new exchange
            again = [(t, g) for t, g in maps if t >= t_back - TOL]
            self.assertTrue(again, "nothing on %s after the return" % topic)
            self.assertEqual(exchange.map_crc(again[0][1]), exchange.map_crc(before[-1]))
            self.assertLess(again[0][0] - t_back, 2.0)
            new = [p for p in self.packets if p[1] == self.leaver and p[2] == obs and p[0] > t_back]
            self.assertTrue(new, "no exchange from %s to %s after its return" % (self.leaver, obs))

    def test_nothing_for_robots_not_yet_discovered(self):
        for obs in self.robots:
            if obs == self.leaver:
                continue
            node = "/%s/map_exchange" % obs
            t_disc = self.first_time(obs, self.leaver, lambda r: r.discovered)
            up = [s for s in self.snaps if s[0] < t_disc - 1
                  and any(node in v for v in s[1].values())]
            self.assertTrue(up, "no snapshot of %s before %s was discovered" % (node, self.leaver))
            for s in up:
                self.assertFalse(self.published_by(s, "/%s/%s/map" % (obs, self.leaver), node))
                self.assertFalse(self.subscribed_by(s, "/%s/exchange/packets" % self.leaver, node))
        for s in self.snaps:                 # a table entry that never shows up gets nothing
            for topic, nodes in list(s[1].items()) + list(s[2].items()):
                if self.absent in topic:
                    self.assertFalse(any(n.endswith("map_exchange") for n in nodes),
                                     "%s has %s at t=%.1f" % (topic, nodes, s[0]))

    def test_relayed_maps_keep_their_origin_and_placement(self):
        """Knowledge travels on as partial maps with placements, never as a merged map.

        From the time the relayer's merger offers placed robots, each exchange carries the
        relayer's own map and every offered robot's map as its own stream, except the receiver's
        own and those placed through the receiver; the receiver publishes them on
        ``robot_j/maps`` bit-identical after the relayer's own map, with the relayer's
        placement, and ``robot_j/map`` stays the relayer's own map."""
        if not self.relayer:
            self.skipTest("no robot relays in this run")
        rl = self.relayer
        self.assertTrue(self.offered, "the stand-in of %s offered nothing" % rl)
        t_offer = self.offered[0][0]
        offered = {}
        for _, cs in self.offered:
            for c in cs:
                offered.setdefault(c.robot, {})[exchange.map_crc(c.grid)] = c
        vias = {c.robot: c.via for _, cs in self.offered for c in cs}
        for r in self.robots:
            if r == rl:
                continue
            expect = {k for k, v in vias.items() if k != r and v != r}
            sent = [p for p in self.packets if p[1] == rl and p[2] == r and p[5].source != rl]
            self.assertEqual({p[5].source for p in sent}, expect, "%s relayed to %s" % (rl, r))
            for stamp, _, _, seq, _, info in sent:
                self.assertGreaterEqual(stamp, t_offer - TOL)
                c = offered[info.source].get(info.crc)
                self.assertIsNotNone(c, "seq %d to %s: a map of %s never offered" % (seq, r, info.source))
            # every own-stream packet before and after carries the relayer's own map
            for p in self.own_stream(rl, r):
                self.assertIn(p[5].crc, self.own[rl])
            got = [g for g in self.relayed.get(r, []) if len(g[1]) > 1]
            self.assertTrue(got, "no relay on /%s/%s/maps" % (r, rl))
            _, last, frame = got[-1]
            self.assertEqual(frame, "%s/map" % rl)
            own, last = last[0], last[1:]
            self.assertEqual((own.robot, own.via, own.pose), (rl, "", (0.0, 0.0, 0.0)))
            self.assertIn(exchange.map_crc(own.grid), self.own[rl])
            self.assertGreater(own.epoch, 1.0e9, "the own map carries no epoch (wall time)")
            self.assertEqual({c.robot for c in last}, expect)
            for c in last:
                ref = offered[c.robot].get(exchange.map_crc(c.grid))
                self.assertIsNotNone(ref, "%s got a map of %s from %s that was never offered"
                                     % (r, c.robot, rl))
                np.testing.assert_array_equal(c.grid.data, ref.grid.data)
                self.assertEqual((c.grid.resolution, c.grid.origin), (ref.grid.resolution,
                                                                      ref.grid.origin))
                self.assertEqual(c.via, rl)
                # the placement travelled with that version of the map (sent together)
                np.testing.assert_allclose(c.pose, ref.pose, atol=1e-12)
                self.assertAlmostEqual(c.stamp, ref.stamp, places=6)

    def test_the_relayer_tells_robots_it_placed_itself_where(self):
        """A robot placed without a relay (via "") is told where, with each exchange: one
        placement packet after the map streams, which the receiver keeps for its current map
        frame and publishes last on ``robot_j/maps`` (an entry with an empty map)."""
        if not self.relayer:
            self.skipTest("no robot relays in this run")
        rl = self.relayer
        t_offer = self.offered[0][0]
        direct = {c.robot for _, cs in self.offered for c in cs if not c.via} & set(self.robots)
        poses = {}
        for _, cs in self.offered:
            for c in cs:
                poses.setdefault(c.robot, []).append(c.pose)
        self.assertTrue(direct, "the stand-in of %s placed no robot of this run itself" % rl)
        self.assertEqual({(p[1], p[2]) for p in self.placements}, {(rl, r) for r in direct},
                         "placement packets sent: %s" % sorted({(p[1], p[2]) for p in self.placements}))
        for stamp, s, r, seq, kind, info in self.placements:
            self.assertGreaterEqual(stamp, t_offer - TOL)
            self.assertEqual((info.source, info.origin, info.width, info.height), (r, s, 0, 0))
            # with an exchange of maps: the own map went out at the same exchange
            self.assertTrue(any(abs(p[0] - stamp) < 1e-6 for p in self.own_stream(s, r)),
                            "placement %d to %s at %.2f without an exchange of maps" % (seq, r, stamp))
            self.assertTrue(any(np.allclose(info.pose, q, atol=1e-9) for q in poses[r]),
                            "placement %d to %s at %r: never offered" % (seq, r, info.pose))
        for r in direct:
            got = [(t, ps) for t, ps in self.relayed_placements.get(r, []) if ps]
            self.assertTrue(got, "%s never published %s's placement of it on /%s/%s/maps" % (r, rl, r, rl))
            (c,) = got[-1][1]
            self.assertEqual((c.robot, c.origin, c.via), (r, rl, ""))
            self.assertTrue(any(np.allclose(c.pose, q, atol=1e-9) for q in poses[r]))
            self.assertGreater(c.epoch, 1.0e9)
        for r in set(self.robots) - direct:
            self.assertFalse(any(ps for _, ps in self.relayed_placements.get(r, [])),
                             "%s published a placement of itself it was never sent" % r)
        bad = [(n, t) for n, t in self.logs if n.endswith("map_exchange") and "bad callback" in t]
        self.assertEqual(bad, [])

    def test_malformed_and_foreign_packets_are_logged_and_harmless(self):
        a, b = self.robots[0], self.robots[1]
        mine = [t for n, t in self.logs if n == "/%s/map_exchange" % a]
        what = "injected at sim %.1f s; %s logged:\n  %s" % (
            self.inject_clock, a, "\n  ".join([t for t in mine if b in t or "robot_9" in t][:40]))
        rej = [t for t in mine if "rejected packet" in t and "[%s]" % b in t]
        self.assertGreaterEqual(len(rej), 2, what)
        self.assertTrue(any("claiming to be from [robot_9]" in t for t in mine), what)
        self.assertTrue(any("relay of the map of [%s]: that is my own map" % a in t for t in mine), what)
        self.assertTrue(any("relay of the map of [robot_9]: not in my robot table" in t for t in mine),
                        what)
        for _, contribs, _ in self.relayed.get(a, []):
            self.assertFalse({c.robot for c in contribs[1:]} & {a, "robot_9"},
                             "%s published a refused relay: %s" % (a, [c.robot for c in contribs]))
        nacks = [m for t, m in self.acks if not m.ok and m.receiver == b]
        self.assertGreaterEqual(len(nacks), 2, "acks of %s: %s" % (a, [(t, m.receiver, m.seq, m.ok)
                                                                     for t, m in self.acks]))
        # robot_0 carried on: maps of robot_1 still arrived (and intact, see the CRC test)
        arrived = [t for t, g in self.got.get((a, b), [])]
        later = [t for t in arrived if t > self.inject_clock + 1]
        self.assertTrue(later, "no map of %s reached %s after the bad packets (maps at %s)"
                        % (b, a, arrived))
        errors = [(n, t) for n, t in self.logs if n.endswith("map_exchange") and "failed:" in t]
        self.assertEqual(errors, [])

    def test_team_tables_and_poses(self):
        for p in self.robots:
            self.assertTrue(self.team[p], "no team message from %s" % p)
            rows = self.team[p][-1][1]
            self.assertEqual(rows[p].state, -1)
            self.assertFalse(rows[self.absent].discovered)
        a, b = self.robots[0], self.robots[1]
        self.assertGreater(self.poses.get((a, b), 0), 10)
        self.assertGreater(self.poses.get((b, a), 0), 10)


if __name__ == "__main__":
    rostest.rosrun(PKG, "team_check", TeamCheck)
