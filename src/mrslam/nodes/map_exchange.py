"""map_exchange node: dynamic per-teammate topics and rendezvous map exchange.

Per robot (in its namespace). Follows ``team`` (from robot_table): when a
teammate j is discovered it creates ``robot_j/map`` (nav_msgs/OccupancyGrid,
latched: the last map received from j) and ``robot_j/pose``
(geometry_msgs/PoseStamped: j's pose in j's map frame) under this robot's
namespace, and starts listening to j; when j departs they are torn down
(nothing is advertised or subscribed for a robot that is not discovered).
What was received from j is kept: when j is discovered again its last map is
republished at once and the delta encoding carries on where it stopped.

A map goes to j while j's state is 1 and at least ``~exchange_timeout``
seconds (sim time) have passed since their last exchange. What is sent is
this robot's own partial ``map`` and, each as a stream of its own, the partial
maps of the other robots the merger has placed (``contributions``, with their
placements in this robot's map frame), except j's own and those placed through
j (j has them). Packets are deltas against the last map j acknowledged on that
stream (see :mod:`mrslam.exchange`). If the merger placed j's map itself (its own
alignment, or the known start poses), a placement packet follows the own map, telling
j where: j may place this robot by its inverse when its own alignment finds nothing. Every packet is logged with the exchange's
number, receiver, sequence number, stamp, whose map, kind, size and the map's
CRC-32; every map received is logged with sender, sequence number and CRC-32.
Everything j sent is published on ``robot_j/maps`` (mrslam/MapContributions,
latched, poses in j's map frame: j's own partial map first, then the maps it
relays, then, with an empty map, j's placement of this robot's map frame if j sent
one for this robot's current map frame), and j's own map also on ``robot_j/map`` (``info.map_load_time`` is when
j made it). Every map carries its owner's epoch, the time its map_exchange
started (above the newest epoch it used before, kept in ``~epoch_file`` across
reboots, so a clock that is behind after a reboot still gives a newer one), or
the time its SLAM node was seen to begin a new map (a restart of
the SLAM node alone: a new ``info.map_load_time``, :class:`mrslam.relay.MapStart`):
a teammate that restarts begins a new map frame, so what it relayed before
(placed in its old frame) is dropped as soon as a map of its new epoch
arrives. A map_exchange restarted alone, under a SLAM node that kept running, keeps
the epoch of that map (its last run left the map's start, last stamp, publisher and
epoch on the parameter server, ``~own_map_state``, saved before any new epoch goes
out; :meth:`mrslam.relay.MapStart.carried_on_by`): the same map frame, so
teammates keep their placements of it. Relaying partial maps, not the seed's
merged global map, keeps the merger from aligning a map that holds its own
walls and from merging anyone's cells twice (:mod:`mrslam.relay`).

Transport (``~mode``): ``single`` — one master, packets on the topics
``/robot_i/exchange/packets`` and acks on ``/robot_i/exchange/acks``;
``multi`` — one master per robot, packets over TCP between the robots' IPs
from the robot table (:mod:`mrslam.transport`). In multi mode each transfer
runs on its own worker (at most one per teammate at a time, hard timeout
``~transfer_timeout``), and poses go out on a separate thread with a short
timeout (``~pose_send_timeout``), so a teammate whose master vanishes
mid-transfer never delays the timers, the other teammates or the poses.

Hardening: malformed or corrupt packets, packets from robots that are not in
the table or not discovered, packets addressed to someone else and
inconsistent own maps are logged and dropped (a packet whose map cannot be
rebuilt is NACKed on its stream, so the sender falls back to a full map; one
whose header cannot even be read names no stream, and its NACK resets
nothing); relays of this robot's own map or of robots not in its table are
decoded and acknowledged but never published; a failed transfer is logged and
retried at the next exchange (over TCP a failure ends that exchange's
remaining streams; the own map always goes first).
"""

import copy
import json
import math
import os
import threading
import time

import rosgraph
import rospkg
import rospy
import tf2_ros
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import String

from mrslam import exchange, team
from mrslam.msg import MapAck, MapPacket, Team
from mrslam.nodes.rosconv import (contributions_from_msg, contributions_to_msg, grid_from_msg,
                                  grid_to_msg, MapContributionsNp, OccupancyGridNp,
                                  quaternion_to_yaw, robot_table_from_params, yaw_to_quaternion)
from mrslam.nodes.shutdown import quiet_at_shutdown, shutting_down
from mrslam.relay import Contribution, MapStart, relays_for
from mrslam.transport import ClockOffset, PacketClient, PacketServer, TransportError


class Codec:
    """Exchange state with one teammate that outlives its topics (departure and return).

    ``lock`` guards sender and receiver: rospy runs the callbacks of each publisher connection
    in its own thread (two publishers on one packet topic deliver concurrently), and acks
    arrive on another thread than the exchange timer's.
    """

    def __init__(self):
        self.lock = threading.Lock()
        self.senders = {}              # stream (whose map) -> MapSender
        self.receivers = {}            # stream (whose map) -> MapReceiver
        self.last_frame = ""           # frame of the teammate's own map (its map is own.grid)
        self.relayed = {}              # robot -> Contribution the teammate relays (its map frame)
        self.own = None                # Contribution: the teammate's own map as last received
        self.placement = None          # Contribution (grid None): its placement of my map frame
        self.placement_seq = 0         # placement packets sent to it
        self.received = 0              # maps of its own received
        self.relays_received = 0       # relayed maps received
        self.rejected = 0              # packets rejected (NACKed)
        self.sent = 0                  # exchanges started
        self.acked = 0                 # exchanges acknowledged ok
        self.failed = 0                # transfers that failed (multi mode)
        self.poses = 0                 # poses received
        self.restart_clock()

    def restart_clock(self):
        """Forget its clock (multi mode: the offset of its clock from mine, measured from its
        poses' arrival; a teammate discovered again may have rebooted). Under ``lock``."""
        self.clock = ClockOffset()
        self.clock_warned = False

    def sender(self, stream):
        return self.senders.setdefault(stream, exchange.MapSender())

    def receiver(self, stream):
        return self.receivers.setdefault(stream, exchange.MapReceiver())


class Mate:
    """What this robot keeps for one discovered teammate: its topics and clients."""

    def __init__(self, prefix, ip, codec):
        self.prefix, self.ip, self.codec = prefix, ip, codec
        self.map_pub = rospy.Publisher("%s/map" % prefix, OccupancyGridNp, queue_size=1, latch=True)
        self.pose_pub = rospy.Publisher("%s/pose" % prefix, PoseStamped, queue_size=5)
        self.maps_pub = rospy.Publisher("%s/maps" % prefix, MapContributionsNp, queue_size=1,
                                        latch=True)
        self.subs = []
        self.map_client = None
        self.pose_client = None
        self.busy = False              # a map transfer to this teammate is in flight
        self.closed = False

    def close(self):
        self.closed = True
        for s in self.subs:
            s.unregister()
        self.subs = []
        self.map_pub.unregister()
        self.pose_pub.unregister()
        self.maps_pub.unregister()


def _guarded(what):
    """Timer/thread callbacks must never raise: rospy's Timer thread dies on an exception."""
    def deco(fn):
        def wrapper(*args, **kwargs):
            try:
                return fn(*args, **kwargs)
            except Exception as e:  # noqa: BLE001 - logged, the node keeps running
                if shutting_down():      # rospy has closed the topics (mrslam.nodes.shutdown)
                    return None
                rospy.logerr("map_exchange: %s failed: %r (continuing)", what, e)
                return None
        wrapper.__name__ = fn.__name__
        return wrapper
    return deco


class MapExchangeNode:
    def __init__(self):
        entries, self.me = robot_table_from_params("map_exchange")
        self.table = {e.prefix: e for e in entries}
        self.mode = rospy.get_param("~mode", "single")
        if self.mode not in ("single", "multi"):
            rospy.logfatal("map_exchange: ~mode must be 'single' or 'multi', got %r", self.mode)
            raise SystemExit(1)
        try:
            self.schedule = exchange.ExchangeSchedule(float(rospy.get_param("~exchange_timeout",
                                                                            30.0)))
        except ValueError as e:
            rospy.logfatal("map_exchange: %s", e)
            raise SystemExit(1)
        too_long = sorted(p for p in self.table if len(p.encode("utf-8")) > exchange.SOURCE_MAX)
        if too_long:
            rospy.logfatal("map_exchange: robot prefixes longer than %d bytes cannot be exchanged: %s",
                           exchange.SOURCE_MAX, ", ".join(too_long))
            raise SystemExit(1)
        # one exchange is one packet per stream (own map, each relayed robot) to each teammate,
        # all on one topic: the queues hold a whole round for the whole team
        self.queue = 8 * max(1, len(self.table))
        self.port = int(rospy.get_param("~transport_port", 11411))
        self.transfer_timeout = float(rospy.get_param("~transfer_timeout", 5.0))
        self.pose_send_timeout = float(rospy.get_param("~pose_send_timeout", 0.5))
        self.map_frame = rospy.get_param("~map_frame", self.me.prefix + "/map")
        self.base_frame = rospy.get_param("~base_frame", self.me.prefix + "/base_link")
        self.mates = {}
        self.codecs = {}
        # when this robot's map frame began: a restart begins a new one (rospy's wall clock)
        self.epoch = time.time()
        self.states = {}
        self.own_map = None           # the own SLAM map's message, and its Grid (checked on arrival)
        self.own_grid = None
        self.map_start = MapStart()   # tells when the own SLAM map began anew (a new map frame)
        self._own_lock = threading.Lock()     # own maps one at a time, their state saved in order
        self._publisher_seen = (None, "")     # ((callerid, map_load_time), XML-RPC URI) last looked up
        # the newest epoch this robot used, on disk: a robot rebooted with its clock behind (no
        # RTC, no NTP yet) still begins a newer map frame than its last run's
        default_file = os.path.join(rospkg.get_ros_home(), "mrslam", "%s.epoch" % self.me.prefix)
        self.epoch_file = rospy.get_param("~epoch_file", default_file)
        self._take_up_saved_state()
        self._contributions_ahead = None   # (map_began, contributions) placed in a map not seen yet
        self.contributions = []       # the merger's placed robots, to relay
        self.exchanges = 0
        self.bytes_sent = 0
        self.raw_bytes = 0
        self._warned = set()
        self._lock = threading.RLock()
        self._pose_cv = threading.Condition()
        self._pose_out = None

        self.tf_buffer = tf2_ros.Buffer()
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.pose_pub = rospy.Publisher("pose", PoseStamped, queue_size=5)
        self.stats_pub = rospy.Publisher("~stats", String, queue_size=1, latch=True)
        self.packet_pub = rospy.Publisher("exchange/packets", MapPacket, queue_size=self.queue)
        self.ack_pub = rospy.Publisher("exchange/acks", MapAck, queue_size=self.queue)
        rospy.Subscriber("map", OccupancyGridNp, self._on_own_map, queue_size=1)
        rospy.Subscriber("contributions", MapContributionsNp, self._on_contributions, queue_size=1)
        rospy.Subscriber("team", Team, self._on_team, queue_size=5)

        if self.mode == "multi":
            self.bind_ip = rospy.get_param("~bind_ip", self.me.ip)
            try:
                self.server = PacketServer(self.bind_ip, self.port, self._on_tcp_map,
                                           self._on_tcp_pose, timeout=self.transfer_timeout)
            except (OSError, OverflowError) as e:
                rospy.logfatal("map_exchange: cannot listen on %s:%d: %s", self.bind_ip, self.port, e)
                raise SystemExit(1)
            self.server.start()
            threading.Thread(target=self._pose_send_loop, daemon=True, name="pose-send").start()
            rospy.loginfo("map_exchange: multi-master transport listening on %s:%d", self.bind_ip,
                          self.port)
        # reset=True: a clock jumping back (bag played in a loop) must not kill the timers
        rospy.Timer(rospy.Duration(1.0 / float(rospy.get_param("~check_rate", 2.0))), self._on_check,
                    reset=True)
        rospy.Timer(rospy.Duration(1.0 / float(rospy.get_param("~pose_rate", 5.0))),
                    self._on_pose_timer, reset=True)
        rospy.loginfo("map_exchange: %s ready (%s master, exchange timeout %.1f s)",
                      self.me.prefix, self.mode, self.schedule.timeout)

    def _warn_once(self, key, text):
        if key not in self._warned:
            self._warned.add(key)
            rospy.logwarn("map_exchange: %s", text)

    # ---- teammates appear and leave -------------------------------------------------
    @quiet_at_shutdown
    def _on_team(self, msg):
        with self._lock:
            for rs in msg.robots:
                if rs.prefix == self.me.prefix:
                    continue
                if rs.prefix not in self.table:
                    self._warn_once(("team", rs.prefix), "ignoring [%s] in the team message: not in "
                                    "my robot table" % rs.prefix)
                    continue
                self.states[rs.prefix] = rs.state
                if rs.discovered and rs.prefix not in self.mates:
                    self._add_mate(rs.prefix)
                elif not rs.discovered and rs.prefix in self.mates:
                    self._remove_mate(rs.prefix)

    def _add_mate(self, prefix):
        rospy.loginfo("map_exchange: adding teammate [%s]: publishing %s and %s", prefix,
                      rospy.resolve_name("%s/map" % prefix), rospy.resolve_name("%s/pose" % prefix))
        codec = self.codecs.get(prefix)
        if codec is None:
            codec = self.codecs[prefix] = Codec()
        else:
            with codec.lock:
                codec.restart_clock()      # back from a departure: its clock may have been reset
        m = Mate(prefix, self.table[prefix].ip, codec)
        if self.mode == "single":
            m.subs.append(rospy.Subscriber("/%s/exchange/packets" % prefix, MapPacket,
                                           self._on_packet_msg, callback_args=prefix,
                                           queue_size=self.queue))
            m.subs.append(rospy.Subscriber("/%s/exchange/acks" % prefix, MapAck,
                                           self._on_ack_msg, callback_args=prefix,
                                           queue_size=self.queue))
            m.subs.append(rospy.Subscriber("/%s/pose" % prefix, PoseStamped,
                                           self._on_pose_msg, callback_args=prefix, queue_size=5))
        else:
            src = self.bind_ip if self.bind_ip not in ("", "0.0.0.0") else None
            # maps: no client backoff, the exchange timeout already paces the retries (a backoff
            # longer than it would skip exchanges over a lossy but working link)
            m.map_client = PacketClient(m.ip, self.port, self.me.prefix,
                                        timeout=self.transfer_timeout, backoff_initial=0.0,
                                        backoff_max=0.0, source_ip=src)
            m.pose_client = PacketClient(m.ip, self.port, self.me.prefix,
                                         timeout=self.pose_send_timeout, backoff_max=5.0,
                                         source_ip=src)
        self.mates[prefix] = m
        if codec.own is not None:   # what we know of it is not lost while it was away
            m.map_pub.publish(grid_to_msg(codec.own.grid, codec.last_frame, rospy.Time.now(),
                                          made=rospy.Time.from_sec(codec.own.stamp)))
        if codec.own is not None or codec.relayed:
            m.maps_pub.publish(self._maps_msg(m))

    def _remove_mate(self, prefix):
        rospy.loginfo("map_exchange: removing teammate [%s] (departed); its topics are torn down",
                      prefix)
        self.mates.pop(prefix).close()
        # the time of the last exchange is kept: a link that flaps (departure, return) must not
        # trade maps faster than the exchange timeout

    # ---- what this robot has to send ------------------------------------------------
    def _epoch_on_disk(self):
        """The epoch in ``~epoch_file`` (0 without one: none, unreadable or malformed, logged)."""
        if not self.epoch_file:
            return 0.0
        try:
            with open(self.epoch_file) as f:
                text = f.read(64)
        except FileNotFoundError:
            return 0.0
        except OSError as e:
            rospy.logwarn("map_exchange: cannot read %s (%s); my epoch follows the clock alone"
                          % (self.epoch_file, e))
            return 0.0
        try:
            epoch = float(text)
            if not MapStart.valid_epoch(epoch):
                raise ValueError("out of range")
        except ValueError as e:
            rospy.logerr("map_exchange: ignoring %s: %r is no epoch (%s)" % (self.epoch_file,
                                                                             text, e))
            return 0.0
        return epoch

    def _save_epoch(self, epoch):
        """Write `epoch` to ``~epoch_file`` (atomically: a crash leaves the old one or the new)."""
        if not self.epoch_file:
            return
        tmp = "%s.%d.tmp" % (self.epoch_file, os.getpid())
        try:
            os.makedirs(os.path.dirname(os.path.abspath(self.epoch_file)), exist_ok=True)
            with open(tmp, "w") as f:
                f.write(repr(float(epoch)))
            os.replace(tmp, self.epoch_file)
        except OSError as e:
            rospy.logwarn("map_exchange: cannot keep my epoch in %s (%s)" % (self.epoch_file, e))

    def _take_up_saved_state(self):
        """What the runs before left: the epoch goes above every epoch they used (``~epoch_file``
        and the parameter server), even if the clock went back; and if this node restarted
        alone, ``_saved`` = (MapStart, epoch) of the last run's own map, kept until the first
        own map tells whether it is the same one."""
        self.epoch = max(self.epoch, self._epoch_on_disk() + 1e-3)
        self._saved, floor = self._saved_map_state()
        if floor is not None:
            self.epoch = max(self.epoch, floor + 1e-3)
            self._save_state(self._saved[0].state(self._saved[1], self.epoch) if self._saved
                             else MapStart().state(self.epoch))
        self._save_epoch(self.epoch)

    def _saved_map_state(self):
        """((MapStart, epoch) or None, floor or None): the own map as the last run of this node
        on this master left it on the parameter server (``~own_map_state``)."""
        state = rospy.get_param("~own_map_state", None)
        if state is None:
            return None, None
        try:
            start, epoch, floor = MapStart.from_state(state)
        except ValueError as e:
            rospy.logerr("map_exchange: ignoring %s: %s (my first map begins a new map frame)"
                         % (rospy.resolve_name("~own_map_state"), e))
            return None, None
        return ((start, epoch) if start.keeps else None), floor

    def _save_state(self, state):
        try:
            rospy.set_param("~own_map_state", state)
        except Exception as e:  # noqa: BLE001 - the master is gone: nothing to keep it in
            rospy.logwarn_throttle(30.0, "map_exchange: cannot keep my map's state on the "
                                   "parameter server: %r" % (e,))

    def _publisher(self, msg, began):
        """XML-RPC URI of the node that sent the own map `msg` ("" unknown): tells a map carried
        on by the same SLAM process from one of a new process under the same name."""
        callerid = getattr(msg, "_connection_header", None) or {}
        callerid = callerid.get("callerid", "")
        if not callerid:
            return ""
        key = (callerid, began)
        if self._publisher_seen[0] != key:
            try:
                uri = rosgraph.Master(rospy.get_name()).lookupNode(callerid)
            except Exception as e:  # noqa: BLE001 - unknown: this map is never taken for the saved one
                rospy.logwarn_throttle(30.0, "map_exchange: cannot look up [%s], the publisher of "
                                       "my map: %r" % (callerid, e))
                return ""
            self._publisher_seen = (key, uri)
        return self._publisher_seen[1]

    def _next_map_start(self, began, stamp, publisher):
        """(MapStart, epoch, what: "resumed", "other", "renewed" or "") once the own map (began,
        stamp) from `publisher` is taken; changes nothing (the caller saves, then applies)."""
        saved = self._saved if began > 0 else None   # a map without a start tells nothing yet
        if saved is not None and saved[0].carried_on_by(began, stamp, publisher):
            # this node restarted under a running SLAM node: the same map, the same map frame,
            # so teammates keep their placements of it
            start = copy.copy(saved[0])
            start.update(began, stamp, publisher)
            return start, saved[1], "resumed"
        start = copy.copy(self.map_start)
        if start.update(began, stamp, publisher):
            # the SLAM node restarted: its new map is a new map frame, as after a restart of the
            # whole robot, and nothing placed in the old one may be relayed any more
            return start, max(time.time(), self.epoch + 1e-3), "renewed"
        return start, self.epoch, "other" if saved is not None else ""

    def _on_own_map(self, msg):
        try:        # checked before anything else: a malformed map must not begin a map frame
            grid = grid_from_msg(msg)
        except ValueError as e:
            rospy.logerr_throttle(10.0, "map_exchange: ignoring a malformed %s (%s): %s" % (
                rospy.resolve_name("map"), "no map yet" if self.own_map is None else "the last good one stays",
                e))
            return
        began, stamp = msg.info.map_load_time.to_nsec(), msg.header.stamp.to_nsec()
        with self._own_lock:
            publisher = self._publisher(msg, began)
            with self._lock:
                start, epoch, what = self._next_map_start(began, stamp, publisher)
            # saved before a new epoch can go out: a restart never takes up an older one
            self._save_state(start.state(epoch))
            if what == "renewed":
                self._save_epoch(epoch)
            with self._lock:
                old, self.map_start, self.epoch = self.epoch, start, epoch
                if began > 0:
                    self._saved = None
                self.own_map, self.own_grid = msg, grid
                if what == "renewed":
                    ahead, self._contributions_ahead = self._contributions_ahead, None
                    # (the merger may have placed robots in the new frame before this node saw it)
                    self.contributions = ahead[1] if ahead and ahead[0] == start.began else []
        if what == "resumed":
            rospy.loginfo("map_exchange: my SLAM map is the one my last run had (map_load_time "
                          "%.3f, the same SLAM process): keeping its map frame (epoch %.3f)"
                          % (began * 1e-9, epoch))
        elif what == "other":
            rospy.loginfo("map_exchange: my SLAM map is not the one my last run had: a new map "
                          "frame (epoch %.3f)" % epoch)
        elif what == "renewed":
            rospy.logwarn("map_exchange: my SLAM map began anew (map_load_time %.3f): a new map "
                          "frame (epoch %.3f after %.3f); relaying nothing placed in the old one"
                          % (began * 1e-9, epoch, old))
            # the teammates' placements of my old map frame no longer hold
            with self._lock:
                mates = list(self.mates.values())
            for m in mates:
                with m.codec.lock:
                    had, m.codec.placement = m.codec.placement is not None, None
                if had:
                    self._publish(m, m.maps_pub, self._maps_msg(m))

    def _on_contributions(self, msg):
        try:
            contribs = contributions_from_msg(msg)
        except ValueError as e:
            rospy.logerr("map_exchange: ignoring the merger's %s: %s"
                         % (rospy.resolve_name("contributions"), e))
            return
        ok = []
        for c in contribs:
            if c.robot == self.me.prefix or max(len(c.robot.encode("utf-8")),
                                                len(c.origin.encode("utf-8"))) > exchange.SOURCE_MAX:
                self._warn_once(("relay", c.robot), "not relaying the map of [%s] (%s)" % (
                    c.robot, "my own" if c.robot == self.me.prefix else "prefix longer than %d bytes"
                    % exchange.SOURCE_MAX))
                continue
            ok.append(c)
        began = msg.map_began.to_nsec()
        with self._lock:
            if self.map_start.same_frame(began):
                self.contributions = ok
                return
            ahead = began > self.map_start.began
            if ahead:      # placed in a map this node has not seen yet: kept for it
                self._contributions_ahead = (began, ok)
        rospy.loginfo("map_exchange: %s the merger's placements in %s map frame (map_load_time %.3f)"
                      % ("keeping" if ahead else "ignoring", "a newer" if ahead else "an ended",
                         began * 1e-9))

    def _current_map(self):
        """(Grid, frame, stamp, epoch, contributions) of the own partial map, taken together (a
        SLAM restart changes them together), or Nones."""
        with self._lock:
            msg, grid, epoch, contribs = self.own_map, self.own_grid, self.epoch, self.contributions
        if msg is not None:
            return grid, msg.header.frame_id, msg.header.stamp.to_sec(), epoch, contribs
        return None, None, None, None, None

    def _streams(self, prefix, own):
        """[(whose map, Grid, pose in my map frame, made, frame, origin, epoch)] to send to `prefix`:
        the own map, then :func:`mrslam.relay.relays_for` `prefix`."""
        grid, frame, made, epoch, contribs = own
        out = [(self.me.prefix, grid, (0.0, 0.0, 0.0), made, frame, self.me.prefix, epoch)]
        for c in relays_for(prefix, contribs):
            out.append((c.robot, c.grid, c.pose, c.stamp, "%s/map" % c.robot,
                        c.origin or self.me.prefix, c.epoch))
        return out

    def _placement_for(self, prefix, own):
        """The merger's placement of `prefix`'s map frame to tell it of (a Contribution), if the
        merger placed it itself (its own alignment or the known start poses: no relay, not
        resting on `prefix`'s own placement of this robot), else None."""
        for c in own[4]:
            if c.robot == prefix and not c.via and (c.origin or self.me.prefix) == self.me.prefix:
                return c
        return None

    @_guarded("exchange check")
    def _on_check(self, _event):
        now = rospy.get_time()
        with self._lock:
            due = [m for p, m in self.mates.items()
                   if self.schedule.due(p, self.states.get(p, 0), now) and not m.busy]
        if due:
            own = self._current_map()
            if own[0] is None:
                rospy.logwarn_throttle(30.0, "map_exchange: teammate in range but no map yet on %s"
                                       % rospy.resolve_name("map"))
                due = []
        for m in due:
            self._exchange(m, self._streams(m.prefix, own), now, self._placement_for(m.prefix, own))
        self._publish_stats()

    def _exchange(self, m, streams, now, placement=None):
        """One exchange with teammate m: a packet per stream (own map first, then relays), and
        right after the own map the placement packet of `placement` (m's map frame in mine), if
        any."""
        c = m.codec
        self.schedule.mark(m.prefix, now)
        self.exchanges += 1
        c.sent += 1
        packets = []
        frame_epoch = streams[0][6]   # the own map's (always the first stream): the relays' frame
        for k, (source, grid, pose, made, frame, origin, epoch) in enumerate(streams):
            with c.lock:
                sender = c.sender(source)
                seq, pkt = sender.next_packet(grid, source=source, pose=pose,
                                              stamp=min(max(made, 0.0), exchange.MAX_STAMP),
                                              origin=origin, epoch=epoch, frame_epoch=frame_epoch)
            kind = exchange.peek(pkt)[0]
            self.bytes_sent += len(pkt)
            self.raw_bytes += grid.width * grid.height + 120   # a full OccupancyGrid on the wire
            rospy.loginfo("map_exchange: exchange #%d -> [%s] seq %d stamp %.2f: %s map of [%s] %dx%d "
                          "crc 0x%08x, %d bytes (session %d)%s", self.exchanges, m.prefix, seq, now,
                          "full" if kind == exchange.FULL else "delta", source, grid.width,
                          grid.height, exchange.map_crc(grid), len(pkt), sender.session,
                          "" if source == self.me.prefix else
                          ", relayed at (%.3f m, %.3f m, %.2f deg)" % (pose[0], pose[1],
                                                                      math.degrees(pose[2])))
            self._send(m, source, seq, kind, pkt, frame, now, packets)
            if k == 0 and placement is not None:     # right after the own map (module docstring)
                self._send_placement(m, placement, frame_epoch, now, packets)
        if packets:
            m.busy = True
            threading.Thread(target=self._transfer, args=(m, packets), daemon=True,
                             name="exchange-%s" % m.prefix).start()

    def _send(self, m, source, seq, kind, pkt, frame, now, packets):
        """One packet of an exchange with m: published on the packet topic (single mode) or
        appended to `packets` as (source, seq, packet) for the transfer thread (multi mode)."""
        if self.mode == "single":
            out = MapPacket(sender=self.me.prefix, receiver=m.prefix, seq=seq, kind=kind, data=pkt)
            out.header.stamp = rospy.Time.from_sec(now)
            out.header.frame_id = frame
            self.packet_pub.publish(out)
        else:
            packets.append((source, seq, pkt))

    def _send_placement(self, m, placement, frame_epoch, now, packets):
        """The placement packet of one exchange with m (right after the own map, before the
        relays: a relay that fails does not take it with it); its stream is None."""
        c = m.codec
        with c.lock:
            c.placement_seq += 1
            seq = c.placement_seq
        pkt = exchange.encode_placement(seq, m.prefix, placement.pose,
                                        min(max(placement.stamp, 0.0), exchange.MAX_STAMP),
                                        self.me.prefix, placement.epoch, frame_epoch)
        self.bytes_sent += len(pkt)
        rospy.loginfo("map_exchange: exchange #%d -> [%s]: its map frame is at (%.3f m, %.3f m, "
                      "%.2f deg) in mine (my own placement), %d bytes", self.exchanges, m.prefix,
                      placement.pose[0], placement.pose[1], math.degrees(placement.pose[2]), len(pkt))
        self._send(m, None, seq, exchange.PLACEMENT, pkt, self.map_frame, now, packets)

    def _transfer(self, m, packets):
        """Send one exchange's packets in turn (multi mode); a failure ends the exchange."""
        c = m.codec
        try:
            for source, seq, pkt in packets:
                t0 = time.monotonic()
                try:
                    ack_seq, ok = m.map_client.send_map(pkt)
                except TransportError as e:
                    c.failed += 1
                    rospy.logwarn("map_exchange: transfer of seq %d (%s) to [%s] at %s:%d "
                                  "failed: %s (retrying at the next exchange)", seq,
                                  "its placement" if source is None else "[%s]'s map" % source,
                                  m.prefix, m.ip, self.port, e)
                    return
                if source is None:      # a placement: not acknowledged (its log says if unused)
                    continue
                self._on_ack(m, source, ack_seq, ok, sent_seq=seq)
                if ok:
                    rospy.loginfo("map_exchange: [%s] acknowledged seq %d of [%s]'s map (%.0f ms)",
                                  m.prefix, ack_seq, source, 1000 * (time.monotonic() - t0))
        except Exception as e:  # noqa: BLE001
            c.failed += 1
            rospy.logerr("map_exchange: transfer to [%s] failed unexpectedly: %r", m.prefix, e)
        finally:
            m.busy = False

    def _publish_stats(self):
        with self._lock:
            per = {p: {"sent": c.sent, "acked": c.acked, "failed": c.failed,
                       "received": c.received, "rejected": c.rejected, "poses": c.poses,
                       "relays_received": c.relays_received, "relays": sorted(c.relayed),
                       "discovered": p in self.mates, "state": self.states.get(p, 0)}
                   for p, c in self.codecs.items()}
        self.stats_pub.publish(String(data=json.dumps({
            "exchanges": self.exchanges, "bytes_sent": self.bytes_sent,
            "raw_full_bytes": self.raw_bytes,
            "received": {p: v["received"] for p, v in per.items()}, "mates": per})))

    # ---- receiving ------------------------------------------------------------------
    def _accept_map(self, sender, packet, frame_id=""):
        """Decode one packet from `sender`; returns (stream, seq, ok) to acknowledge."""
        with self._lock:
            m = self.mates.get(sender)
        if m is None:
            why = ("not in my robot table" if sender not in self.table else
                   "not a discovered teammate (olsrd has no good link to %s, its address in my table, "
                   "yet)" % self.table[sender].ip)
            rospy.logwarn_throttle(10.0, "map_exchange: ignoring a map from [%s], %s" % (sender, why))
            return "", 0, False
        c = m.codec
        try:
            h = exchange.info(packet)
        except exchange.PacketError as e:
            c.rejected += 1
            rospy.logwarn("map_exchange: rejected packet from [%s] (%s); asking for a full map",
                          sender, e)
            return "", 0, False
        if h.kind == exchange.PLACEMENT:
            return self._accept_placement(m, h)
        source = h.source or sender
        refused = source != sender and (source == self.me.prefix or source not in self.table)
        if refused:
            # decoded and acknowledged all the same (so the sender keeps sending small deltas),
            # never published
            self._warn_once(("relayed", sender, source), "ignoring [%s]'s relay of the map of [%s]: "
                            "%s" % (sender, source, "that is my own map" if source == self.me.prefix
                                    else "not in my robot table"))
        with c.lock:
            rx = c.receiver(source)
            restarts = rx.restarts
            grid, seq, ok = rx.receive(packet)
            restarted = rx.restarts != restarts
            session, why = rx.session, rx.last_error
        if restarted:
            rospy.loginfo("map_exchange: [%s] restarted its stream of [%s]'s map (new session %d): "
                          "following its new maps", sender, source, session)
        if refused:
            pass
        elif grid is not None and source == sender and c.own is not None and h.epoch < c.own.epoch:
            rospy.logwarn("map_exchange: ignoring a map of [%s] from an earlier map frame (epoch %.3f "
                          "before %.3f)", sender, h.epoch, c.own.epoch)
        elif grid is not None and source == sender:
            c.received += 1
            with c.lock:
                if c.own is not None and h.epoch > c.own.epoch:
                    c.relayed.clear()    # placed in its old map frame: its new one begins now
                    c.placement = None
                    rospy.loginfo("map_exchange: [%s] began a new map frame (epoch %.3f after %.3f): "
                                  "dropping what it relayed before", sender, h.epoch, c.own.epoch)
                c.own = Contribution(sender, "", (0.0, 0.0, 0.0), h.stamp, grid, sender, h.epoch)
            c.last_frame = frame_id or "%s/map" % sender
            self._publish(m, m.maps_pub, self._maps_msg(m))
            self._publish(m, m.map_pub, grid_to_msg(grid, c.last_frame, rospy.Time.now(),
                                                    made=rospy.Time.from_sec(h.stamp)))
            rospy.loginfo("map_exchange: received map seq %d from [%s] (%dx%d crc 0x%08x, %d bytes)",
                          seq, sender, grid.width, grid.height, exchange.map_crc(grid), len(packet))
        elif grid is not None and (c.own is None or h.frame_epoch != c.own.epoch):
            # placed in a map frame of the sender that is not the one of its map here (it
            # restarted and its new map has not arrived, or a late packet of its old run)
            rospy.logwarn_throttle(10.0, "map_exchange: not using [%s]'s relay of [%s]: placed in its "
                                   "map frame of epoch %.3f, its map here is of %s" % (
                                       sender, source, h.frame_epoch,
                                       "none" if c.own is None else "%.3f" % c.own.epoch))
        elif grid is not None:
            c.relays_received += 1
            with c.lock:
                c.relayed[source] = Contribution(source, sender, h.pose, h.stamp, grid,
                                                 h.origin or sender, h.epoch)
            self._publish(m, m.maps_pub, self._maps_msg(m))
            rospy.loginfo("map_exchange: received the map of [%s] relayed by [%s], seq %d (%dx%d crc "
                          "0x%08x, %d bytes) at (%.3f m, %.3f m, %.2f deg) in [%s]'s map", source,
                          sender, seq, grid.width, grid.height, exchange.map_crc(grid), len(packet),
                          h.pose[0], h.pose[1], math.degrees(h.pose[2]), sender)
        if not ok:
            c.rejected += 1
            rospy.logwarn("map_exchange: rejected packet %d from [%s] (%s); asking for a full map",
                          seq, sender, why)
        return source, seq, ok

    def _accept_placement(self, m, h):
        """A placement packet (info `h`) from teammate m: where m placed my map frame in its own.
        Kept (and published on robot_m/maps) if it is m's own placement of my current map frame,
        in m's map frame whose map is here. Returns (stream, seq, ok) to acknowledge."""
        c, sender = m.codec, m.prefix
        with self._lock:
            epoch = self.epoch
        with c.lock:      # checked and kept together: a map of a new frame may arrive meanwhile
            mate_epoch = c.own.epoch if c.own is not None else None
            if h.source != self.me.prefix:
                why = "it places [%s], not me" % h.source
            elif h.origin != sender:
                why = "it names [%s]'s placement, not its own" % h.origin
            elif h.epoch != epoch:
                why = ("it was made on my map frame of epoch %.3f, mine is of %.3f (one of us "
                       "restarted)" % (h.epoch, epoch))
            elif mate_epoch is None or h.frame_epoch != mate_epoch:
                why = "it is in its map frame of epoch %.3f, its map here is of %s" % (
                    h.frame_epoch, "none" if mate_epoch is None else "%.3f" % mate_epoch)
            else:
                why = ""
                old = c.placement
                c.placement = Contribution(self.me.prefix, "", h.pose, h.stamp, None, sender, h.epoch)
        if why:
            rospy.loginfo_throttle(10.0, "map_exchange: not using [%s]'s placement of my map frame: %s"
                                   % (sender, why))
            return "", h.seq, False
        if old is None or old.pose != h.pose:      # (only the pose matters to the merger)
            self._publish(m, m.maps_pub, self._maps_msg(m))
            rospy.loginfo("map_exchange: [%s] places my map frame at (%.3f m, %.3f m, %.2f deg) in its "
                          "map (its own placement, on my map of %.2f)", sender, h.pose[0], h.pose[1],
                          math.degrees(h.pose[2]), h.stamp)
        return "", h.seq, True

    def _maps_msg(self, m):
        """robot_j/maps: j's own map (if any) first, then what it relays, then its placement of
        my current map frame (an empty map), if it sent one."""
        with self._lock:
            epoch = self.epoch
        with m.codec.lock:
            contribs = ([m.codec.own] if m.codec.own is not None else []) + \
                [m.codec.relayed[k] for k in sorted(m.codec.relayed)]
            if m.codec.placement is not None and m.codec.placement.epoch == epoch:
                contribs.append(m.codec.placement)
        return contributions_to_msg(contribs, "%s/map" % m.prefix, rospy.Time.now())

    @quiet_at_shutdown
    def _on_packet_msg(self, msg, prefix):
        if msg.receiver != self.me.prefix:
            return
        if msg.sender != prefix:
            self._warn_once(("spoof", prefix, msg.sender), "ignoring a packet claiming to be from "
                            "[%s] on [%s]'s topic" % (msg.sender, prefix))
            return
        source, seq, ok = self._accept_map(prefix, bytes(msg.data), msg.header.frame_id)
        ack = MapAck(sender=self.me.prefix, receiver=prefix, source=source, seq=seq, ok=ok)
        ack.header.stamp = rospy.Time.now()
        self.ack_pub.publish(ack)

    def _on_ack_msg(self, msg, prefix):
        if msg.receiver != self.me.prefix or msg.sender != prefix:
            return
        with self._lock:
            m = self.mates.get(prefix)
        if m is not None:
            self._on_ack(m, msg.source, msg.seq, msg.ok)

    def _on_ack(self, m, source, seq, ok, sent_seq=None):
        """An acknowledgement from teammate m (either transport) of packet seq of stream source
        (multi mode: ``sent_seq`` is the packet's own seq; a refusal before decoding says 0)."""
        with m.codec.lock:
            sender = m.codec.senders.get(source)
            if sender is not None:
                sender.on_ack(seq, ok)
        if sender is None:
            return          # a reply to a packet that was never ours (garbage someone injected)
        if ok:
            m.codec.acked += 1
        elif sent_seq is not None and seq != sent_seq:
            rospy.logwarn("map_exchange: [%s] did not take seq %d of [%s]'s map: it refused the "
                          "packet before decoding it (I am not a discovered teammate of it yet, "
                          "it has another address for me, or the packet was unreadable; its log "
                          "says which); the next exchange sends it in full", m.prefix, sent_seq,
                          source)
        else:
            rospy.logwarn("map_exchange: [%s] rejected seq %d of [%s]'s map (it could not use it: "
                          "its log says why); the next exchange sends it in full", m.prefix, seq,
                          source)

    def _on_tcp_map(self, sender, packet):
        return self._accept_map(sender, packet)[1:]

    # ---- poses ----------------------------------------------------------------------
    @_guarded("pose timer")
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
            with self._pose_cv:       # hand over to the sender thread, never block here
                self._pose_out = (t.header.stamp.to_sec(), p.pose.position.x, p.pose.position.y,
                                  quaternion_to_yaw(t.transform.rotation))
                self._pose_cv.notify()

    def _pose_send_loop(self):
        while not rospy.is_shutdown():
            with self._pose_cv:
                if self._pose_out is None:
                    self._pose_cv.wait(0.5)
                pose, self._pose_out = self._pose_out, None
            if pose is None:
                continue
            with self._lock:
                mates = [m for m in self.mates.values()
                         if self.states.get(m.prefix, 0) == team.GOOD_LINK and m.pose_client.ready()]
            for m in mates:
                try:
                    m.pose_client.send_pose(*pose)
                except TransportError:
                    pass   # poses are best effort; the client's backoff limits retries
                except Exception as e:  # noqa: BLE001
                    rospy.logerr_throttle(10.0, "map_exchange: sending a pose to [%s] failed: %r"
                                          % (m.prefix, e))

    def _on_pose_msg(self, msg, prefix):
        with self._lock:
            m = self.mates.get(prefix)
        if m is not None:
            m.codec.poses += 1
            self._publish(m, m.pose_pub, msg)

    def _on_tcp_pose(self, sender, stamp, x, y, yaw):
        with self._lock:
            m = self.mates.get(sender)
        if m is None or m.closed:
            return
        # its stamp is of its own clock: on mine, shifted by the offset seen in arrivals (robots
        # without a common clock would otherwise give the filter poses minutes old or ahead)
        c = m.codec
        now = rospy.Time.now().to_sec()
        warn = None
        with c.lock:        # the transport serves each connection on its own thread
            c.poses += 1
            if now > 0.0:   # (sim time before the first /clock: no measure of the offset)
                offset = c.clock.update(now, stamp)
                if abs(offset) > 1.0 and not c.clock_warned:
                    c.clock_warned, warn = True, offset
                elif abs(offset) <= 0.5:
                    c.clock_warned = False
            local = c.clock.local(stamp)
        if warn is not None:
            rospy.logwarn("map_exchange: [%s]'s clock is %.1f s %s mine (its poses arrive so); "
                          "its poses are restamped on my clock. Synchronised clocks (NTP, chrony) "
                          "make the stamps of all the team's data comparable"
                          % (sender, abs(warn), "behind" if warn > 0 else "ahead of"))
        p = PoseStamped()
        p.header.stamp = rospy.Time.from_sec(max(0.0, local))
        p.header.frame_id = "%s/map" % sender
        p.pose.position.x, p.pose.position.y = x, y
        p.pose.orientation = yaw_to_quaternion(yaw)
        self._publish(m, m.pose_pub, p)

    @staticmethod
    def _publish(m, pub, msg):
        """Publish on a teammate's topic unless it departed meanwhile (topic torn down) or the
        node is shutting down (rospy closes every topic while callbacks may still run)."""
        if m.closed:
            return
        try:
            pub.publish(msg)
        except rospy.ROSException:
            if not m.closed and not shutting_down():
                raise


def main():
    rospy.init_node("map_exchange")
    MapExchangeNode()
    rospy.spin()
