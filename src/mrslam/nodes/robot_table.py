"""robot_table node: the robot table, kept current from olsrd's link tables.

Publishes ``team`` (mrslam/Team, latched, on every change) and
``wifi_neighbours_list`` (mrslam/WifiNeighbours, 1 Hz), and logs the table in
English when it changes. olsrd is polled on a background thread, so a silent
or slow daemon never delays what this node publishes; a failed poll keeps the
last table (marked stale) until ``~stale_timeout`` passes, then links count as
missing. Failed polls are retried with exponential backoff up to
``~olsrd_backoff_max`` seconds; a reply larger than ``~olsrd_max_bytes`` is
refused. Nothing the daemon sends (or fails to send) can stop the poller
thread or the timers: unexpected errors are logged and the loop carries on.
"""

import math
import threading
import time

import rospy

from mrslam import team
from mrslam.msg import NeighbourQuality, RobotState, Team, WifiNeighbours
from mrslam.nodes.rosconv import robots_file_param
from mrslam.nodes.shutdown import shutting_down
from mrslam.olsr import OlsrClient, OlsrClientError, link_table


class RobotTableNode:
    def __init__(self):
        robots_file = robots_file_param("robot_table")
        self_prefix = rospy.get_param("~self_prefix", "")
        self_ip = rospy.get_param("~self_ip", "")
        try:
            entries = team.load_robot_table(robots_file)
            me = team.find_self(entries, self_prefix, self_ip)
            self.state = team.TeamState(
                entries, me,
                quality_threshold=float(rospy.get_param("~quality_threshold", 80.0)),
                hysteresis=float(rospy.get_param("~hysteresis", 5.0)),
                hold_time=float(rospy.get_param("~hold_time", 10.0)))
        except (team.RobotTableError, ValueError) as e:
            rospy.logfatal("robot_table: %s", e)
            raise SystemExit(1)
        self.me = me
        poll_rate = float(rospy.get_param("~poll_rate", 1.0))
        self.stale_timeout = float(rospy.get_param("~stale_timeout", 3.0 / max(poll_rate, 1e-3)))
        try:
            self.client = OlsrClient(host=rospy.get_param("~olsrd_host", "127.0.0.1"),
                                     # unset or empty: the plugin's, 2006 txtinfo, 9090 jsoninfo
                                     port=rospy.get_param("~olsrd_port", ""),
                                     plugin=rospy.get_param("~olsrd_plugin", "txtinfo"),
                                     timeout=float(rospy.get_param("~olsrd_timeout", 1.0)),
                                     max_bytes=int(rospy.get_param("~olsrd_max_bytes", 256 * 1024)),
                                     backoff_max=float(rospy.get_param("~olsrd_backoff_max", 5.0)))
        except (ValueError, TypeError) as e:
            rospy.logfatal("robot_table: bad olsrd parameters: %s", e)
            raise SystemExit(1)
        self.team_pub = rospy.Publisher("team", Team, queue_size=1, latch=True)
        self.wifi_pub = rospy.Publisher("wifi_neighbours_list", WifiNeighbours, queue_size=1)
        self._lock = threading.Lock()
        self._links = {}            # ip -> team.Link from the last good poll
        self._links_wall = -math.inf
        self._poll_period = 1.0 / max(poll_rate, 1e-3)
        self._last_text = None
        self._stale_logged = False
        self._fail_kind, self._fail_logged = None, -math.inf
        threading.Thread(target=self._poll_loop, daemon=True, name="olsrd-poll").start()
        self._publish_team()
        rospy.Timer(rospy.Duration(self._poll_period), self._on_tick, reset=True)
        rospy.Timer(rospy.Duration(1.0), self._on_wifi, reset=True)
        rospy.loginfo("robot_table: I am %s (%s); polling olsrd %s at %s:%d every %.1f s",
                      me.prefix, me.ip, self.client.plugin, self.client.host, self.client.port,
                      self._poll_period)

    def _poll_loop(self):
        # wall-clock pacing: olsrd answers in wall time whatever the sim clock does
        while not rospy.is_shutdown():
            t0 = time.monotonic()
            try:
                self._poll_once()
            except Exception as e:  # noqa: BLE001 - never let the poller thread die
                rospy.logerr_throttle(10.0, "robot_table: unexpected error while polling olsrd: "
                                            "%r (continuing)" % (e,))
            time.sleep(max(0.05, self._poll_period - (time.monotonic() - t0)))

    def _poll_once(self):
        if not self.client.due():
            return
        try:
            info = self.client.poll()
        except OlsrClientError as e:
            # a new kind of failure is always logged, the same one again at most every 10 s
            kind, now = type(e).__name__, time.monotonic()
            if kind != self._fail_kind or now - self._fail_logged >= 10.0:
                self._fail_kind, self._fail_logged = kind, now
                with self._lock:
                    had_table = self._links_wall > -math.inf
                rospy.logwarn("robot_table: olsrd poll failed (%s), %s; is olsrd running with the "
                              "%s plugin on %s:%d?"
                              % (e, "keeping the last table as stale" if had_table else
                                 "no olsrd table yet: every teammate counts as unreachable",
                                 self.client.plugin, self.client.host, self.client.port))
            return
        self._fail_kind = None
        links = {ip: team.Link(li.quality_pct, li.lq, li.nlq, li.etx)   # quality_pct is in [0, 100]
                 for ip, li in link_table(info).items()}
        with self._lock:
            self._links, self._links_wall = links, time.monotonic()

    def _current_links(self):
        with self._lock:
            age = time.monotonic() - self._links_wall
            fresh = age <= self.stale_timeout
            links = dict(self._links) if fresh else {}
        if not fresh and self._links_wall > -math.inf and not self._stale_logged:
            self._stale_logged = True
            rospy.logwarn("robot_table: no good olsrd reply for %.1f s: treating every link as "
                          "missing until olsrd answers again" % age)
        elif fresh and self._stale_logged:
            self._stale_logged = False
            rospy.loginfo("robot_table: olsrd answers again")
        return links

    def _on_tick(self, _event):
        try:
            self._tick()
        except Exception as e:  # noqa: BLE001 - a rospy Timer thread dies on an exception
            if not shutting_down():     # rospy has closed the topics (mrslam.nodes.shutdown)
                rospy.logerr("robot_table: update failed: %r (continuing)", e)

    def _tick(self):
        now = rospy.get_time()
        events = self.state.update(now, self._current_links())
        for ev in events:
            if ev.kind == "discovered":
                rospy.loginfo("robot_table: discovered teammate [%s]", ev.prefix)
            elif ev.kind == "departed":
                rospy.loginfo("robot_table: teammate [%s] departed", ev.prefix)
            elif ev.kind == "state":
                rospy.loginfo("robot_table: teammate [%s] now in state %d", ev.prefix, ev.state)
        text = self.state.describe()
        if events or text != self._last_text:
            if text != self._last_text:
                rospy.loginfo("robot_table: %s", text)
            self._last_text = text
            self._publish_team()

    def _publish_team(self):
        msg = Team()
        msg.header.stamp = rospy.Time.now()
        msg.self_prefix = self.me.prefix
        for entry, state, discovered, link, last_seen in self.state.snapshot():
            rs = RobotState(prefix=entry.prefix, ip=entry.ip, state=state, discovered=discovered,
                            link_quality=link.quality, lq=link.lq, nlq=link.nlq, etx=link.etx)
            if last_seen is not None:
                rs.last_seen = rospy.Time.from_sec(max(0.0, last_seen))
            msg.robots.append(rs)
        self.team_pub.publish(msg)

    def _on_wifi(self, _event):
        try:
            self._publish_wifi()
        except Exception as e:  # noqa: BLE001
            if not shutting_down():
                rospy.logerr_throttle(10.0, "robot_table: neighbour list failed: %r" % (e,))

    def _publish_wifi(self):
        msg = WifiNeighbours(self_ip=self.me.ip)
        msg.header.stamp = rospy.Time.now()
        for ip, link in sorted(self._current_links().items()):
            msg.neighbours.append(NeighbourQuality(ip=ip, quality=link.quality))
        self.wifi_pub.publish(msg)


def main():
    rospy.init_node("robot_table")
    RobotTableNode()
    rospy.spin()
