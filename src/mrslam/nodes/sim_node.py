"""sim node: the multi-robot simulator (Stage replacement) with olsrd stand-ins.

Runs :class:`mrslam.sim.Simulator` on a world file and, per robot ``P``,
publishes ``/P/base_scan`` (sensor_msgs/LaserScan), ``/P/odom``
(nav_msgs/Odometry), ``/P/base_pose_ground_truth`` (nav_msgs/Odometry in
``~world_frame``), tf ``P/odom -> P/base_link`` and static tf
``P/base_link -> P/base_laser_link``; listens to ``/P/cmd_vel``
(geometry_msgs/Twist: teleop takes over from the route; each message drives
the robot for 0.5 s, then it stops until the next one). It drives ``/clock`` (run the graph with ``/use_sim_time`` true) at
``~real_time_factor`` times real time (0: as fast as it can) and publishes
``/sim/mission_done`` (std_msgs/Bool, latched) when every route is finished.
Robots waiting at a ``hold`` waypoint are listed in ``/sim/holding``
(std_msgs/String, JSON list, latched, on change); a ``/sim/release``
(std_msgs/String: a prefix) lets one go on; a ``/sim/power_off`` (a prefix)
switches a robot off, as a fault: it stops where it is (its body stays an
obstacle), its sensors stop publishing and its radio goes silent. ``~laser_nan_ratio`` and
``~laser_inf_ratio`` (default: the world file's) inject NaN / +inf readings
into every robot's laser (fault tests).

``~start_after_topic`` (e.g. ``/{prefix}/map_metadata``; default empty: start
at once) holds every robot still at its start pose (sim time runs, sensors
publish) until a message has arrived on that topic for each of the first
``~start_robots`` robots (0: all), or ``~start_timeout`` wall seconds have
passed (logged). A SLAM map frame is the odometry frame at the first scan the
node processes: a robot that drives off before its SLAM node is up (a loaded
machine takes seconds to start a team) bakes the odometry error of those
first metres into its map frame, which no alignment can then undo.

For the radio it plays olsrd: each robot's stand-in of the ``~olsrd_plugin``
(txtinfo, default, or jsoninfo) listens on the robot's address from
``~robots_file`` (loopback 127.0.1.x by default) and ``~olsrd_port`` (unset or
empty: the plugin's default port, 2006 or 9090), and serves the links of a
path-loss model of distance and walls (:mod:`mrslam.sim.radio`).

``~team_robots`` N (default 0: not checked) says that the robot stacks robot_0
.. robot_(N-1) run beside the simulator (team_sim.launch): the node exits at
start-up with an error if the world or the robot table lacks one of them.
"""

import json
import math
import threading
import time

import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, String
from tf2_msgs.msg import TFMessage

from mrslam import sim as msim
from mrslam import team
from mrslam.nodes.rosconv import LaserScanNp, odometry_msg, olsrd_plugin_port_from_params, sim_scan_msg, transform_msg
from mrslam.olsr import OlsrStandinServer
from mrslam.sim import radio as mradio


def _stamp(t):
    return rospy.Time.from_sec(t)


class SimNode:
    def __init__(self):
        world_file = rospy.get_param("~world")
        try:
            self.world = msim.load_world(world_file)
        except msim.WorldError as e:
            rospy.logfatal("sim: %s", e)
            raise SystemExit(1)
        for k in ("nan_ratio", "inf_ratio"):
            if rospy.has_param("~laser_" + k):
                v = float(rospy.get_param("~laser_" + k))
                if not 0.0 <= v <= 1.0:
                    rospy.logfatal("sim: ~laser_%s must be a fraction in [0, 1], got %g", k, v)
                    raise SystemExit(1)
                for spec in self.world.robots:
                    setattr(spec.laser, k, v)
        if any(s.laser.nan_ratio > 0 or s.laser.inf_ratio > 0 for s in self.world.robots):
            rospy.logwarn("sim: laser fault injection: %s", ", ".join(
                "%s NaN %.1f%% +inf %.1f%%" % (s.prefix, 100 * s.laser.nan_ratio, 100 * s.laser.inf_ratio)
                for s in self.world.robots))
        self.sim = msim.Simulator(self.world, seed=int(rospy.get_param("~seed", 0)),
                                  start_time=float(rospy.get_param("~start_time", 0.0)),
                                  dt=float(rospy.get_param("~dt", 0.01)))
        self.rtf = float(rospy.get_param("~real_time_factor", 1.0))
        self.clock_period = 1.0 / float(rospy.get_param("~clock_rate", 100.0))
        self.duration = float(rospy.get_param("~duration", 0.0))
        self.world_frame = rospy.get_param("~world_frame", "world")
        self.prefixes = self.sim.prefixes
        self.table = self._robot_table()   # ~robots_file, read once (team check, radio)
        self._check_team()
        self._cmds = {}
        self._cmd_lock = threading.Lock()

        self.clock_pub = rospy.Publisher("/clock", Clock, queue_size=10)
        self.tf_pub = rospy.Publisher("/tf", TFMessage, queue_size=100)
        self.done_pub = rospy.Publisher("/sim/mission_done", Bool, queue_size=1, latch=True)
        self.holding_pub = rospy.Publisher("/sim/holding", String, queue_size=1, latch=True)
        self._releases = []
        self._power_off = []
        self.off = set()
        rospy.Subscriber("/sim/release", String, self._on_release, queue_size=10)
        rospy.Subscriber("/sim/power_off", String, self._on_power_off, queue_size=10)
        self.scan_pub, self.odom_pub, self.truth_pub = {}, {}, {}
        for p in self.prefixes:
            self.scan_pub[p] = rospy.Publisher("/%s/base_scan" % p, LaserScanNp, queue_size=10)
            self.odom_pub[p] = rospy.Publisher("/%s/odom" % p, Odometry, queue_size=20)
            self.truth_pub[p] = rospy.Publisher("/%s/base_pose_ground_truth" % p, Odometry,
                                                queue_size=20)
            rospy.Subscriber("/%s/cmd_vel" % p, Twist, self._on_cmd_vel, callback_args=p,
                             queue_size=5)
        self._start_topic = rospy.get_param("~start_after_topic", "")
        self._start_timeout = float(rospy.get_param("~start_timeout", 60.0))
        n_start = int(rospy.get_param("~start_robots", 0))
        self._waiting = set()
        self._start_subs = []
        if self._start_topic:
            self._waiting = set(self.prefixes[:n_start] if n_start > 0 else self.prefixes)
            for p in sorted(self._waiting):
                self._start_subs.append(rospy.Subscriber(self._start_topic.format(prefix=p), rospy.AnyMsg,
                                                         self._on_started, callback_args=p, queue_size=1))
        self.static_tf = tf2_ros.StaticTransformBroadcaster()
        self.static_tf.sendTransform([self._laser_mount(p) for p in self.prefixes])

        self.servers = []
        self.radio = None
        if rospy.get_param("~olsrd", True):
            self._start_radio()
        rospy.loginfo("sim: world %s with %d robots (%s), %s", world_file, len(self.prefixes),
                      ", ".join(self.prefixes),
                      "as fast as possible" if self.rtf <= 0 else "%.1fx real time" % self.rtf)

    def _robot_table(self):
        """The ~robots_file entries (None without one); exits on a bad file."""
        robots_file = rospy.get_param("~robots_file", "")
        if not robots_file:
            return None
        try:
            return team.load_robot_table(robots_file)
        except team.RobotTableError as e:
            rospy.logfatal("sim: %s", e)
            raise SystemExit(1)

    def _check_team(self):
        """~team_robots stacks robot_0 .. robot_(N-1) run beside the sim: each needs its robot."""
        n = int(rospy.get_param("~team_robots", 0) or 0)
        table = self.table
        why = msim.team_mismatch(self.world, n, None if table is None else [e.prefix for e in table],
                                 rospy.get_param("~robots_file", ""))
        if why:
            rospy.logfatal("sim: %s", why)
            raise SystemExit(1)

    def _start_radio(self):
        ips = {e.prefix: e.ip for e in self.table} if self.table else {}
        params = mradio.RadioParams()
        for k in vars(params):
            if rospy.has_param("~radio/" + k):
                setattr(params, k, type(getattr(params, k))(rospy.get_param("~radio/" + k)))
        self.radio = mradio.RadioModel(self.world.grid, params,
                                       np.random.default_rng(int(rospy.get_param("~seed", 0)) + 7),
                                       {p: ips[p] for p in self.prefixes if p in ips})
        self.radio.update(self.sim.time, {p: q[:2] for p, q in self.sim.robot_poses().items()})
        plugin, port = olsrd_plugin_port_from_params("sim")
        for p in self.prefixes:
            ip = self.radio.ip(p)
            if not ip.startswith("127."):
                rospy.logwarn("sim: %s has address %s, not loopback: its olsrd stand-in is not "
                              "started (the simulator only serves loopback addresses)", p, ip)
                continue
            try:
                srv = OlsrStandinServer(ip, port, self.radio.state_provider(p), plugin=plugin)
                srv.start()
            except OSError as e:
                rospy.logfatal("sim: cannot serve olsrd %s for %s on %s:%d: %s", plugin, p, ip, port, e)
                raise SystemExit(1)
            self.servers.append(srv)
            rospy.loginfo("sim: olsrd %s stand-in for %s on %s:%d", plugin, p, ip, port)

    def _laser_mount(self, p):
        return transform_msg(p + "/base_link", p + "/base_laser_link", *self.world.robot(p).laser.pose,
                             _stamp(self.sim.time))

    def _on_power_off(self, msg):
        with self._cmd_lock:
            self._power_off.append(msg.data)

    def _on_started(self, _msg, prefix):
        with self._cmd_lock:
            self._waiting.discard(prefix)

    def _hold_at_start(self, t_wall0):
        """Keep every robot still while some robot's stack is not up yet (called every step)."""
        if not self._start_topic:
            return
        with self._cmd_lock:
            waiting = sorted(self._waiting)
        if waiting and time.monotonic() - t_wall0 > self._start_timeout:
            rospy.logwarn("sim: no %s after %.0f s (wall); starting the routes anyway",
                          ", ".join(self._start_topic.format(prefix=p) for p in waiting), self._start_timeout)
            waiting = []
        if not waiting:
            self._start_topic = ""
            for sub in self._start_subs:
                sub.unregister()
            rospy.loginfo("sim: routes start at t = %.1f s", self.sim.time)
            return
        for p in self.prefixes:   # renewed every step; the route resumes two steps after the last
            if p not in self.off:
                self.sim.set_cmd_vel(p, 0.0, 0.0, timeout=2.0 * self.sim.dt, then="route")

    def _on_release(self, msg):
        with self._cmd_lock:
            self._releases.append(msg.data)

    def _on_cmd_vel(self, msg, prefix):
        with self._cmd_lock:
            self._cmds[prefix] = (msg.linear.x, msg.angular.z)

    # ------------------------------------------------------------------ main loop
    def run(self):
        sim = self.sim
        t_wall0, t_sim0 = time.monotonic(), sim.time
        next_clock = sim.time
        next_radio = sim.time
        done_sent = False
        last_report = time.monotonic()
        holding = None
        while not rospy.is_shutdown():
            with self._cmd_lock:
                cmds, self._cmds = self._cmds, {}
                releases, self._releases = self._releases, []
                offs, self._power_off = self._power_off, []
            for p in offs:
                if p in sim.robots:
                    self.off.add(p)
                    rospy.logwarn("sim: %s switched off at t = %.1f s", p, sim.time)
                else:
                    rospy.logwarn("sim: /sim/power_off for unknown robot %r", p)
            for p in self.off:
                sim.set_cmd_vel(p, 0.0, 0.0, timeout=1.0)   # stopped (the watchdog keeps it so)
            self._hold_at_start(t_wall0)
            for p in releases:
                if p in sim.robots:
                    sim.release(p)
                    rospy.loginfo("sim: %s released at t = %.1f s", p, sim.time)
                else:
                    rospy.logwarn("sim: /sim/release for unknown robot %r", p)
            for p, (v, w) in cmds.items():
                if p in self.off:
                    continue
                if math.isfinite(v) and math.isfinite(w):
                    sim.set_cmd_vel(p, v, w)
                else:
                    rospy.logwarn_throttle(5.0, "sim: ignoring non-finite cmd_vel for %s" % p)
            samples = sim.step()
            now = sim.time
            stamp = _stamp(now)
            if now + 1e-9 >= next_clock:
                self.clock_pub.publish(Clock(clock=stamp))
                next_clock += self.clock_period
            # odometry and its tf first, then the scans of the same instant: a consumer that
            # looks up odom -> base_link at a scan's stamp finds it already there
            samples = [s for s in samples if s.prefix not in self.off]
            tfs = [self._publish_odom(s, stamp) for s in samples if not isinstance(s, msim.LaserScan)]
            if tfs:
                self.tf_pub.publish(TFMessage(transforms=tfs))
            for s in samples:
                if isinstance(s, msim.LaserScan):
                    self._publish_scan(s, stamp)
            if self.radio is not None and now >= next_radio:
                self.radio.update(now, {p: q[:2] for p, q in sim.robot_poses().items() if p not in self.off})
                next_radio += 0.1
            h = sim.holding()
            if h != holding:
                holding = h
                self.holding_pub.publish(String(data=json.dumps(h)))
            if not done_sent and sim.mission_done():
                done_sent = True
                self.done_pub.publish(Bool(data=True))
                rospy.loginfo("sim: all routes done at t = %.1f s", now)
            if self.duration > 0 and now - t_sim0 >= self.duration:
                rospy.loginfo("sim: duration %.1f s reached", self.duration)
                break
            if self.rtf > 0:
                ahead = (now - t_sim0) / self.rtf - (time.monotonic() - t_wall0)
                if ahead > 0:
                    time.sleep(ahead)
            if time.monotonic() - last_report > 10.0:
                last_report = time.monotonic()
                rospy.loginfo("sim: t = %.1f s (%.1fx real time)", now,
                              (now - t_sim0) / max(1e-6, time.monotonic() - t_wall0))
        for srv in self.servers:
            srv.stop()

    def _publish_scan(self, s, stamp):
        self.scan_pub[s.prefix].publish(sim_scan_msg(s, stamp))

    def _publish_odom(self, o, stamp):
        self.odom_pub[o.prefix].publish(odometry_msg(o.frame_id, o.child_frame_id, o.x, o.y, o.theta,
                                                     o.v, o.w, stamp))
        gx, gy, gth = self.sim.true_pose(o.prefix)
        gv, gw = self.sim.true_velocity(o.prefix)
        self.truth_pub[o.prefix].publish(odometry_msg(self.world_frame, o.child_frame_id, gx, gy, gth,
                                                      gv, gw, stamp))
        return transform_msg(o.frame_id, o.child_frame_id, o.x, o.y, o.theta, stamp)


def main():
    rospy.init_node("sim")
    node = SimNode()
    node.run()
