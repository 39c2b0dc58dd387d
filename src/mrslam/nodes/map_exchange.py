"""map_exchange node: dynamic per-teammate topics and rendezvous map exchange.

Per robot (in its namespace). Follows ``team`` (from robot_table): when a
teammate j is discovered it creates ``robot_j/map`` (nav_msgs/OccupancyGrid,
latched: the last map received from j) and ``robot_j/pose``
(geometry_msgs/PoseStamped: j's pose in j's map frame) under this robot's
namespace, and starts listening to j; when j departs they are torn down.

A map goes to j while j's state is 1 and at least ``~exchange_timeout``
seconds (sim time) have passed since their last exchange. What is sent is
this robot's current map: ``global_map`` once it has merged one, else its
own partial ``map``; packets are deltas against the last map j acknowledged
(see :mod:`mrslam.exchange`).

Transport (``~mode``): ``single`` — one master, packets on the topics
``/robot_i/exchange/packets`` and acks on ``/robot_i/exchange/acks``;
``multi`` — one master per robot, packets over TCP between the robots' IPs
from the robot table (:mod:`mrslam.transport`), which survives a teammate's
master vanishing mid-transfer.
"""

import json
import queue
import threading

import rospy
import tf2_ros
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import String

from mrslam import exchange, team
from mrslam.msg import MapAck, MapPacket, Team
from mrslam.nodes.rosconv import (OccupancyGridNp, grid_from_msg, grid_to_msg, quaternion_to_yaw,
                                  yaw_to_quaternion)
from mrslam.transport import PacketClient, PacketServer, TransportError


class Mate:
    """What this robot keeps for one discovered teammate."""

    def __init__(self, prefix, ip):
        self.prefix, self.ip = prefix, ip
        self.sender = exchange.MapSender()
        self.receiver = exchange.MapReceiver()
        self.map_pub = rospy.Publisher("%s/map" % prefix, OccupancyGridNp, queue_size=1, latch=True)
        self.pose_pub = rospy.Publisher("%s/pose" % prefix, PoseStamped, queue_size=5)
        self.subs = []
        self.client = None
        self.received = 0

    def close(self):
        for s in self.subs:
            s.unregister()
        self.map_pub.unregister()
        self.pose_pub.unregister()


class MapExchangeNode:
    def __init__(self):
        try:
            entries = team.load_robot_table(rospy.get_param("~robots_file"))
            self.me = team.find_self(entries, rospy.get_param("~self_prefix", ""),
                                     rospy.get_param("~self_ip", ""))
        except team.RobotTableError as e:
            rospy.logfatal("map_exchange: %s", e)
            raise SystemExit(1)
        self.table = {e.prefix: e for e in entries}
        self.mode = rospy.get_param("~mode", "single")
        if self.mode not in ("single", "multi"):
            rospy.logfatal("map_exchange: ~mode must be 'single' or 'multi', got %r", self.mode)
            raise SystemExit(1)
        self.schedule = exchange.ExchangeSchedule(float(rospy.get_param("~exchange_timeout", 30.0)))
        self.port = int(rospy.get_param("~transport_port", 11411))
        self.map_frame = rospy.get_param("~map_frame", self.me.prefix + "/map")
        self.base_frame = rospy.get_param("~base_frame", self.me.prefix + "/base_link")
        self.mates = {}
        self.states = {}
        self.own_map = None
        self.global_map = None
        self.exchanges = 0
        self.bytes_sent = 0
        self.raw_bytes = 0
        self._lock = threading.RLock()
        self._outbox = queue.Queue(maxsize=16)

        self.tf_buffer = tf2_ros.Buffer()
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.pose_pub = rospy.Publisher("pose", PoseStamped, queue_size=5)
        self.stats_pub = rospy.Publisher("~stats", String, queue_size=1, latch=True)
        self.packet_pub = rospy.Publisher("exchange/packets", MapPacket, queue_size=8)
        self.ack_pub = rospy.Publisher("exchange/acks", MapAck, queue_size=8)
        rospy.Subscriber("map", OccupancyGridNp, self._on_own_map, queue_size=1)
        rospy.Subscriber("global_map", OccupancyGridNp, self._on_global_map, queue_size=1)
        rospy.Subscriber("team", Team, self._on_team, queue_size=5)

        if self.mode == "multi":
            bind_ip = rospy.get_param("~bind_ip", self.me.ip)
            try:
                self.server = PacketServer(bind_ip, self.port, self._on_tcp_map, self._on_tcp_pose)
            except OSError as e:
                rospy.logfatal("map_exchange: cannot listen on %s:%d: %s", bind_ip, self.port, e)
                raise SystemExit(1)
            self.server.start()
            threading.Thread(target=self._send_loop, daemon=True, name="exchange-send").start()
            rospy.loginfo("map_exchange: multi-master transport listening on %s:%d", bind_ip, self.port)
        rospy.Timer(rospy.Duration(1.0 / float(rospy.get_param("~check_rate", 2.0))), self._on_check)
        rospy.Timer(rospy.Duration(1.0 / float(rospy.get_param("~pose_rate", 5.0))), self._on_pose_timer)
        rospy.loginfo("map_exchange: %s ready (%s master, exchange timeout %.0f s)",
                      self.me.prefix, self.mode, self.schedule.timeout)

    # ---- teammates appear and leave -------------------------------------------------
    def _on_team(self, msg):
        with self._lock:
            for rs in msg.robots:
                if rs.prefix == self.me.prefix or rs.prefix not in self.table:
                    continue
                self.states[rs.prefix] = rs.state
                if rs.discovered and rs.prefix not in self.mates:
                    self._add_mate(rs.prefix)
                elif not rs.discovered and rs.prefix in self.mates:
                    self._remove_mate(rs.prefix)

    def _add_mate(self, prefix):
        rospy.loginfo("map_exchange: adding teammate [%s]: publishing %s and %s", prefix,
                      rospy.resolve_name("%s/map" % prefix), rospy.resolve_name("%s/pose" % prefix))
        m = Mate(prefix, self.table[prefix].ip)
        if self.mode == "single":
            m.subs.append(rospy.Subscriber("/%s/exchange/packets" % prefix, MapPacket,
                                           self._on_packet_msg, queue_size=8))
            m.subs.append(rospy.Subscriber("/%s/exchange/acks" % prefix, MapAck,
                                           self._on_ack_msg, queue_size=8))
            m.subs.append(rospy.Subscriber("/%s/pose" % prefix, PoseStamped,
                                           self._on_pose_msg, callback_args=prefix, queue_size=5))
        else:
            m.client = PacketClient(m.ip, self.port, self.me.prefix, timeout=5.0)
        self.mates[prefix] = m

    def _remove_mate(self, prefix):
        rospy.loginfo("map_exchange: removing teammate [%s] (departed); its topics are torn down",
                      prefix)
        self.mates.pop(prefix).close()
        self.schedule.forget(prefix)

    # ---- what this robot has to send ------------------------------------------------
    def _on_own_map(self, msg):
        self.own_map = msg

    def _on_global_map(self, msg):
        self.global_map = msg

    def _current_map(self):
        msg = self.global_map if self.global_map is not None else self.own_map
        return (grid_from_msg(msg), msg.header.frame_id) if msg is not None else (None, None)

    def _on_check(self, _event):
        now = rospy.get_time()
        with self._lock:
            due = [m for p, m in self.mates.items() if self.schedule.due(p, self.states.get(p, 0), now)]
        if not due:
            return
        grid, frame = self._current_map()
        if grid is None:
            rospy.logwarn_throttle(30.0, "map_exchange: teammate in range but no map yet on %s"
                                   % rospy.resolve_name("map"))
            return
        for m in due:
            seq, pkt = m.sender.next_packet(grid)
            kind = exchange.peek(pkt)[0]
            self.schedule.mark(m.prefix, now)
            self.exchanges += 1
            self.bytes_sent += len(pkt)
            self.raw_bytes += grid.width * grid.height + 120   # a full OccupancyGrid on the wire
            rospy.loginfo("map_exchange: exchange #%d -> [%s] seq %d stamp %.2f: %s map %dx%d, "
                          "%d bytes", self.exchanges, m.prefix, seq, now,
                          "full" if kind == exchange.FULL else "delta", grid.width, grid.height,
                          len(pkt))
            if self.mode == "single":
                out = MapPacket(sender=self.me.prefix, receiver=m.prefix, seq=seq, kind=kind,
                                data=pkt)
                out.header.stamp = rospy.Time.now()
                out.header.frame_id = frame
                self.packet_pub.publish(out)
            else:
                try:
                    self._outbox.put_nowait((m, pkt))
                except queue.Full:
                    rospy.logwarn("map_exchange: send queue full, dropping exchange to [%s]", m.prefix)
        self.stats_pub.publish(String(data=json.dumps({
            "exchanges": self.exchanges, "bytes_sent": self.bytes_sent,
            "raw_full_bytes": self.raw_bytes,
            "received": {p: m.received for p, m in self.mates.items()}})))

    def _send_loop(self):
        while not rospy.is_shutdown():
            try:
                m, pkt = self._outbox.get(timeout=0.5)
            except queue.Empty:
                continue
            try:
                seq, ok = m.client.send_map(pkt)
                m.sender.on_ack(seq, ok)
            except TransportError as e:
                rospy.logwarn("map_exchange: transfer to [%s] at %s failed: %s (will retry after "
                              "the exchange timeout)", m.prefix, m.ip, e)

    # ---- receiving ------------------------------------------------------------------
    def _accept_map(self, sender, packet, frame_id=""):
        with self._lock:
            m = self.mates.get(sender)
        if m is None:
            rospy.logwarn_throttle(10.0, "map_exchange: ignoring a map from [%s], not a discovered "
                                         "teammate" % sender)
            return 0, False
        grid, seq, ok = m.receiver.receive(packet)
        if grid is not None:
            m.received += 1
            out = grid_to_msg(grid, frame_id or "%s/map" % sender, rospy.Time.now())
            m.map_pub.publish(out)
            rospy.loginfo("map_exchange: received map seq %d from [%s] (%dx%d)", seq, sender,
                          grid.width, grid.height)
        elif not ok:
            rospy.logwarn("map_exchange: rejected packet %d from [%s]; asking for a full map", seq,
                          sender)
        return seq, ok

    def _on_packet_msg(self, msg):
        if msg.receiver != self.me.prefix:
            return
        seq, ok = self._accept_map(msg.sender, bytes(msg.data), msg.header.frame_id)
        ack = MapAck(sender=self.me.prefix, receiver=msg.sender, seq=seq, ok=ok)
        ack.header.stamp = rospy.Time.now()
        self.ack_pub.publish(ack)

    def _on_ack_msg(self, msg):
        if msg.receiver != self.me.prefix:
            return
        with self._lock:
            m = self.mates.get(msg.sender)
        if m is not None:
            m.sender.on_ack(msg.seq, msg.ok)

    def _on_tcp_map(self, sender, packet):
        return self._accept_map(sender, packet)

    # ---- poses ----------------------------------------------------------------------
    def _on_pose_timer(self, _event):
        try:
            t = self.tf_buffer.lookup_transform(self.map_frame, self.base_frame, rospy.Time(0))
        except (tf2_ros.LookupException, tf2_ros.ConnectivityException,
                tf2_ros.ExtrapolationException):
            return
        p = PoseStamped()
        p.header = t.header
        p.pose.position.x = t.transform.translation.x
        p.pose.position.y = t.transform.translation.y
        p.pose.orientation = t.transform.rotation
        self.pose_pub.publish(p)
        if self.mode == "multi":
            yaw = quaternion_to_yaw(t.transform.rotation)
            with self._lock:
                mates = [m for m in self.mates.values() if m.client.ready()]
            for m in mates:
                try:
                    m.client.send_pose(t.header.stamp.to_sec(), p.pose.position.x,
                                       p.pose.position.y, yaw)
                except TransportError:
                    pass   # poses are best effort; the backoff limits retries

    def _on_pose_msg(self, msg, prefix):
        with self._lock:
            m = self.mates.get(prefix)
        if m is not None:
            m.pose_pub.publish(msg)

    def _on_tcp_pose(self, sender, stamp, x, y, yaw):
        with self._lock:
            m = self.mates.get(sender)
        if m is None:
            return
        p = PoseStamped()
        p.header.stamp = rospy.Time.from_sec(stamp)
        p.header.frame_id = "%s/map" % sender
        p.pose.position.x, p.pose.position.y = x, y
        p.pose.orientation = yaw_to_quaternion(yaw)
        m.pose_pub.publish(p)


def main():
    rospy.init_node("map_exchange")
    MapExchangeNode()
    rospy.spin()
