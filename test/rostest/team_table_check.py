#!/usr/bin/env python3
"""rostest client: robot_table against a misbehaving olsrd (see team_robot_table.test).

Serves robot_0's olsrd txtinfo on 127.0.1.11:22306 itself, in phases: not
running, healthy, garbage, silent (accepts, never answers), huge (1 MiB),
trickling (a byte every 0.2 s), healthy again, then link qualities around the
threshold (hysteresis). Serves robot_1's jsoninfo with an OlsrStandinServer.
"""

import socket
import socketserver
import threading
import time
import unittest

import rosgraph.masterapi
import rospy
import rostest
from rosgraph_msgs.msg import Log

from mrslam.msg import Team, WifiNeighbours
from mrslam.olsr import LinkState, NeighborState, NodeState, OlsrStandinServer
from mrslam.olsr.standin import txtinfo_reply
from rostest_util import wait_for  # noqa: E402 (this folder is on sys.path)

PKG = "mrslam"
ME, R1, R2, R3, UNKNOWN = "127.0.1.1", "127.0.1.2", "127.0.1.3", "127.0.1.4", "127.0.1.99"


def lq8_for(quality_pct):
    """8-bit LQ = NLQ giving about this link quality [%]."""
    return int(round(255 * (quality_pct / 100.0) ** 0.5))


class FakeOlsrd:
    def __init__(self, host, port):
        self.mode = "ok"
        self.links = {R1: 255, R2: 128, UNKNOWN: 255}     # ip -> lq8 (= nlq8)
        self.served = 0
        outer = self

        class H(socketserver.BaseRequestHandler):
            def handle(self):
                outer.serve(self.request)

        class S(socketserver.ThreadingTCPServer):
            allow_reuse_address = True
            daemon_threads = True
        self.srv = S((host, port), H)
        threading.Thread(target=self.srv.serve_forever, daemon=True).start()

    def state(self):
        return NodeState(main_ip=ME, links=[LinkState(ip, q, q) for ip, q in self.links.items()],
                         neighbors=[NeighborState(ip, True) for ip in self.links])

    def serve(self, sock):
        sock.settimeout(3.0)
        try:
            req = sock.recv(1024)
            mode = self.mode
            self.served += 1
            if mode == "ok":
                sock.sendall(txtinfo_reply(req, self.state()))
            elif mode == "garbage":
                sock.sendall(b"\x00\xffHTTP/1.0 200 OK\r\n\r\nTable: Links\n\xfe\xfe garbage 1 2 3\n")
            elif mode == "silent":
                time.sleep(2.5)
            elif mode == "huge":
                sock.sendall(b"HTTP/1.0 200 OK\r\n\r\n" + b"Table: Links\n" + b"x" * (1 << 20))
            elif mode == "trickle":
                for b in txtinfo_reply(req, self.state())[:12]:
                    sock.sendall(bytes([b]))
                    time.sleep(0.2)
        except OSError:
            pass

    def close(self):
        self.srv.shutdown()
        self.srv.server_close()


class TableCheck(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("team_table_check")
        cls.teams, cls.wifi, cls.logs = [], [], []
        rospy.Subscriber("/robot_0/team", Team, lambda m: cls.teams.append((time.monotonic(), m)),
                         queue_size=100)
        rospy.Subscriber("/robot_0/wifi_neighbours_list", WifiNeighbours,
                         lambda m: cls.wifi.append((time.monotonic(), m)), queue_size=100)
        cls.teams1 = []
        rospy.Subscriber("/robot_1/team", Team, lambda m: cls.teams1.append(m), queue_size=100)
        rospy.Subscriber("/rosout", Log, lambda m: cls.logs.append((m.name, m.level, m.msg)),
                         queue_size=1000)
        cls.master = rosgraph.masterapi.Master("/team_table_check")
        cls.json = OlsrStandinServer("127.0.1.12", 22307, lambda: NodeState(
            main_ip=R1, links=[LinkState(ME, 255, 255)], neighbors=[NeighborState(ME, True)]),
            plugin="jsoninfo").start()
        cls.phase = {}
        # 1. olsrd not running yet: the node is up and says nobody is there
        wait_for(lambda: cls.teams, 60, "the first team message")
        cls.phase["off"] = time.monotonic()
        time.sleep(2.0)
        # 2. olsrd comes up, healthy
        cls.olsrd = FakeOlsrd("127.0.1.11", 22306)
        cls.phase["ok"] = time.monotonic()
        wait_for(lambda: cls.row(R1) is not None and cls.row(R1).state == 1, 20, "robot_1 in state 1")
        wait_for(lambda: cls.row(R2) is not None and cls.row(R2).discovered, 20, "robot_2 discovered")
        cls.snap_ok = {r.ip: (r.state, r.discovered, r.link_quality) for r in cls.teams[-1][1].robots}
        time.sleep(2.5)                       # a few neighbour lists of the healthy table
        # 3. hostile replies, 2 s each
        for mode in ("garbage", "silent", "huge", "trickle"):
            cls.olsrd.mode = mode
            cls.phase[mode] = time.monotonic()
            time.sleep(2.0)
        cls.phase["hostile_end"] = time.monotonic()
        wait_for(lambda: not cls.row(R1).discovered, 20, "robot_1 departed (no good table)")
        # 4. healthy again
        cls.olsrd.mode = "ok"
        cls.phase["ok2"] = time.monotonic()
        wait_for(lambda: cls.row(R1).discovered and cls.row(R1).state == 1, 20, "robot_1 back")
        time.sleep(2.0)
        cls.snap_ok2 = {r.ip: (r.state, r.discovered, r.link_quality) for r in cls.teams[-1][1].robots}
        # 5. hovering around the threshold (hysteresis 5 points)
        cls.hover = []
        for q in (82, 78, 82, 77, 82, 70, 79, 82):
            cls.olsrd.links[R1] = lq8_for(q)
            time.sleep(1.2)
            cls.hover.append((q, cls.row(R1).state, cls.row(R1).link_quality))
        cls.alive = cls.master.lookupNode("/robot_0/robot_table")
        cls.olsrd.close()
        cls.json.stop()

    @classmethod
    def row(cls, ip):
        if not cls.teams:
            return None
        for r in cls.teams[-1][1].robots:
            if r.ip == ip:
                return r
        return None

    def test_starts_without_olsrd(self):
        t0 = self.phase["off"]
        first = [m for t, m in self.teams if t <= self.phase["ok"]]
        self.assertTrue(first)
        for r in first[-1].robots:
            self.assertEqual(r.discovered, r.ip == ME)
            self.assertEqual(r.state, -1 if r.ip == ME else 0)
        self.assertTrue(any("olsrd poll failed" in txt for n, lvl, txt in self.logs
                            if n == "/robot_0/robot_table"))
        wifi_off = [m for t, m in self.wifi if t0 < t < self.phase["ok"]]
        self.assertGreaterEqual(len(wifi_off), 1)
        self.assertTrue(all(not m.neighbours for m in wifi_off))

    def test_states_and_unknown_ip(self):
        self.assertEqual(self.snap_ok[ME][0], -1)
        self.assertEqual(self.snap_ok[R1][:2], (1, True))
        self.assertAlmostEqual(self.snap_ok[R1][2], 100.0, delta=0.5)
        self.assertEqual(self.snap_ok[R2][:2], (0, True))
        self.assertAlmostEqual(self.snap_ok[R2][2], 100 * (128 / 255.) ** 2, delta=1.0)
        self.assertEqual(self.snap_ok[R3][:2], (0, False))
        self.assertNotIn(UNKNOWN, self.snap_ok)
        warned = [txt for n, lvl, txt in self.logs if UNKNOWN in txt and n == "/robot_0/robot_table"]
        self.assertEqual(len(warned), 1, warned)           # logged once, for the whole run
        self.assertTrue(any("Neighbours:" in txt and "Active: 1" in txt for n, lvl, txt in self.logs))

    def test_wifi_neighbours_list_at_1hz(self):
        msgs = [(t, m) for t, m in self.wifi if self.phase["ok"] + 1 < t < self.phase["garbage"]]
        ts = [t for t, _ in self.wifi]
        gaps = [b - a for a, b in zip(ts, ts[1:])]
        self.assertTrue(gaps and max(gaps) < 1.6 and min(gaps) > 0.6, gaps)
        self.assertTrue(msgs)
        m = msgs[-1][1]
        self.assertEqual(m.self_ip, ME)
        self.assertEqual(sorted(n.ip for n in m.neighbours), sorted([R1, R2, UNKNOWN]))

    def test_hostile_olsrd_never_blocks_or_kills_the_node(self):
        t0, t1 = self.phase["garbage"], self.phase["hostile_end"]
        wifi = [t for t, _ in self.wifi if t0 <= t <= t1]
        self.assertGreaterEqual(len(wifi), int(t1 - t0) - 2, "wifi list stalled during bad replies")
        self.assertTrue(self.alive)
        warn = [txt for n, lvl, txt in self.logs if n == "/robot_0/robot_table" and "poll failed" in txt]
        for why in ("bad txtinfo reply", "no complete reply", "exceeds 65536 bytes"):
            self.assertTrue(any(why in w for w in warn), "no warning saying %r: %s" % (why, warn))
        self.assertTrue(any("treating every link as missing" in txt for n, lvl, txt in self.logs))
        self.assertTrue(any("olsrd answers again" in txt for n, lvl, txt in self.logs))
        errors = [txt for n, lvl, txt in self.logs if n == "/robot_0/robot_table" and lvl >= Log.ERROR]
        self.assertEqual(errors, [])

    def test_departure_and_rediscovery_rules(self):
        # robot_1 (good link) came back; robot_2 (weak link) stays departed until it reaches 80 %
        self.assertEqual(self.snap_ok2[R1][:2], (1, True))
        self.assertEqual(self.snap_ok2[R2][1], False)
        texts = [txt for n, lvl, txt in self.logs if n == "/robot_0/robot_table"]
        self.assertTrue(any("teammate [robot_1] departed" in t for t in texts))
        self.assertGreaterEqual(sum("discovered teammate [robot_1]" in t for t in texts), 2)

    def test_hysteresis_around_the_threshold(self):
        states = [s for q, s, lq in self.hover]
        # 82 78 82 77 -> stays 1 (only < 75 drops it); 70 -> 0; 79 -> stays 0; 82 -> 1
        self.assertEqual(states, [1, 1, 1, 1, 1, 0, 0, 1], self.hover)

    def test_jsoninfo_plugin(self):
        wait_for(lambda: self.teams1, 5, "robot_1's team")
        rows = {r.prefix: r for r in self.teams1[-1].robots}
        self.assertEqual((rows["robot_0"].state, rows["robot_0"].discovered), (1, True))
        self.assertAlmostEqual(rows["robot_0"].link_quality, 100.0, delta=0.5)


if __name__ == "__main__":
    rostest.rosrun(PKG, "team_table_check", TableCheck)
