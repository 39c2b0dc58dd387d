"""One simulated differential-drive robot: kinematics, route following, odometry.

No ROS. SI units: m, s, rad; poses are (x, y, theta) tuples.

Kinematics: the commanded (v, w) are clipped to the robot's speed limits and
slewed with its acceleration limits, then the pose is integrated exactly
along a circular arc over the physics step. If the new body circle would
overlap a wall, leave the map or overlap another robot, the robot only turns
in place this step (its linear speed drops to 0; ``blocked`` is set). A
blocked robot keeps trying (no replanning); moves that increase the distance
to a robot it already touches are allowed, so robots cannot lock up.

Odometry: every physics step the true body-frame increment (d = v dt along
the arc, dth = w dt) is measured as::

    d'   = trans_scale * d   + N(0, alpha3 |d| + alpha4 |dth|)
    dth' = rot_scale   * dth + N(0, alpha1 |dth| + alpha2 |d|)

(variances in m^2 and rad^2, so the error variance grows linearly with the
distance/angle driven and does not depend on the step) and integrated along
the same kind of arc into the odometry pose, which starts at (0, 0, 0): the
odom frame's origin is the robot's start pose. With all alphas 0 and scales
1 the odometry pose equals start^-1 * ground truth. The odometry twist is
the measured motion since the previous odometry sample divided by its period
(body frame: v [m/s], w [rad/s]).

Route following (turn-then-drive with a pure-pursuit carrot): the robot aims
at a carrot ``LOOKAHEAD`` ahead of its projection on the current leg (the
straight segment from the previous waypoint), so it stays close to the legs
and does not cut corners; if the carrot is more than ``TURN_IN_PLACE`` off
its heading it turns in place first. It slows down to stop at waypoints that
end the route, have a wait or a heading, or turn by more than
``TURN_IN_PLACE``; other waypoints are passed through. A waypoint counts as
reached within ``POS_TOL`` (stopping) or ``LOOKAHEAD`` (passing through);
a waypoint heading within ``ANG_TOL``.

Velocity commands: ``set_cmd_vel(v, w, now, timeout, then)`` switches the
robot to manual mode and drives (v, w) until ``now + timeout``. Without a
newer command it then, with ``then="stop"`` (default), stops (v = w = 0) and
stays in manual mode (a cmd_vel watchdog, like real robot drivers) until
``resume_route()``; with ``then="route"`` it goes back to its route (from
where it is, towards the waypoint it was driving to).
"""

import math

import numpy as np

LOOKAHEAD = 0.35               # [m]
TURN_IN_PLACE = math.radians(35.0)
POS_TOL = 0.05                 # [m]
ANG_TOL = math.radians(2.0)
K_HEADING = 2.5                # [1/s] heading gain


def wrap(a):
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def arc(x, y, th, d, dth):
    """Pose after driving distance d [m] along an arc turning by dth [rad] (body frame)."""
    if abs(dth) < 1e-9:
        return x + d * math.cos(th + 0.5 * dth), y + d * math.sin(th + 0.5 * dth), th + dth
    r = d / dth
    return (x + r * (math.sin(th + dth) - math.sin(th)),
            y - r * (math.cos(th + dth) - math.cos(th)),
            th + dth)


def _clip(v, lim):
    return lim if v > lim else (-lim if v < -lim else v)


class Robot:
    """State of one robot (see module docstring).

    Attributes:
        spec: its ``RobotSpec``.
        x, y, theta: ground-truth pose in the map frame [m, m, rad].
        v, w: actual body velocities [m/s, rad/s].
        odom: odometry pose (x, y, theta) in the robot's odom frame.
        mode: 'route', 'manual' or 'idle' (no route).
        route_index: index of the waypoint being driven to.
        route_state: 'drive', 'align', 'wait' or 'done'.
        blocked: True if the last step's translation was refused.
        arrivals: list of (waypoint index, sim time) when each waypoint's position is reached.
    """

    def __init__(self, spec, odom_rng, laser_rng):
        self.spec = spec
        self.prefix = spec.prefix
        self.x, self.y, self.theta = spec.start
        self.v = self.w = 0.0
        self.odom = (0.0, 0.0, 0.0)
        self._odom_acc = [0.0, 0.0, 0.0]   # measured d, dth and elapsed time since last sample
        self.odom_rng, self.laser_rng = odom_rng, laser_rng
        self.fault_rng = np.random.default_rng(0)   # laser fault injection (the Simulator sets its own)
        self._nbuf = np.empty(0)
        self._nk = 0
        self.mode = "route" if spec.route else "idle"
        self.route_index = 0
        self.route_state = "drive" if spec.route else "done"
        self._leg_start = (self.x, self.y)
        self._stop_cache = None
        self._wait_left = 0.0
        self.cmd = (0.0, 0.0)
        self.cmd_until = -math.inf
        self._then = "stop"
        self.blocked = False
        self.arrivals = []
        self.released = 0         # release() calls not yet used up by a hold waypoint
        self.holding = False      # waiting at a hold waypoint for release()

    @property
    def pose(self):
        return (self.x, self.y, self.theta)

    # ---------------------------------------------------------------- commands
    def set_cmd_vel(self, v, w, now, timeout, then="stop"):
        if then not in ("stop", "route"):
            raise ValueError("then must be 'stop' or 'route', got %r" % (then,))
        self.mode = "manual"
        self.cmd = (float(v), float(w))
        self.cmd_until = now + timeout
        self._then = then

    def release(self):
        """Let the robot go on from a hold waypoint (now, or at the next one it reaches)."""
        self.released += 1

    def resume_route(self):
        if self.spec.route:
            self.mode = "route"
            self._leg_start = (self.x, self.y)
            if self.route_state == "done" and self.spec.loop:
                self.route_state = "drive"
        else:
            self.mode = "idle"

    # ----------------------------------------------------------------- control
    def desired(self, now, dt):
        """(v, w) the robot wants this step."""
        if self.mode == "manual":
            if now < self.cmd_until - 1e-12:
                return self.cmd
            if self._then != "route" or not self.spec.route:
                return (0.0, 0.0)
            self.resume_route()
        if self.mode != "route" or self.route_state == "done":
            return (0.0, 0.0)
        return self._route_control(now, dt)

    def _must_stop_at(self, i):
        key = (i, self._leg_start)
        if self._stop_cache is not None and self._stop_cache[0] == key:
            return self._stop_cache[1]
        val = self._compute_must_stop(i)
        self._stop_cache = (key, val)
        return val

    def _compute_must_stop(self, i):
        route = self.spec.route
        wp = route[i]
        if wp.wait > 0 or wp.theta is not None or wp.hold:
            return True
        if i == len(route) - 1 and not self.spec.loop:
            return True
        nxt = route[(i + 1) % len(route)]
        prev = self._leg_start
        a1 = math.atan2(wp.y - prev[1], wp.x - prev[0])
        a2 = math.atan2(nxt.y - wp.y, nxt.x - wp.x)
        return abs(wrap(a2 - a1)) > TURN_IN_PLACE

    def _advance(self, now):
        self._leg_start = (self.spec.route[self.route_index].x, self.spec.route[self.route_index].y)
        self.route_index += 1
        if self.route_index >= len(self.spec.route):
            if self.spec.loop:
                self.route_index = 0
            else:
                self.route_index = len(self.spec.route) - 1
                self.route_state = "done"
                return
        self.route_state = "drive"

    def _arrived(self, now):
        self.arrivals.append((self.route_index, now))
        wp = self.spec.route[self.route_index]
        if wp.theta is not None:
            self.route_state = "align"
        elif wp.wait > 0 or wp.hold:
            self.route_state, self._wait_left = "wait", wp.wait
        else:
            self._advance(now)

    def _route_control(self, now, dt):
        sp = self.spec
        for _ in range(3):  # state changes take effect in the same step
            wp = sp.route[self.route_index]
            if self.route_state == "align":
                err = wrap(wp.theta - self.theta)
                if abs(err) < ANG_TOL:
                    if wp.wait > 0 or wp.hold:
                        self.route_state, self._wait_left = "wait", wp.wait
                        continue
                    self._advance(now)
                    continue
                return (0.0, self._turn_rate(err))
            if self.route_state == "wait":
                self._wait_left -= dt
                if self._wait_left <= 1e-9:
                    if wp.hold:
                        if self.released <= 0:
                            self.holding = True
                            return (0.0, 0.0)
                        self.released -= 1
                        self.holding = False
                    self._advance(now)
                    continue
                return (0.0, 0.0)
            if self.route_state == "done":
                return (0.0, 0.0)
            # drive
            gx, gy = wp.x, wp.y
            dist = math.hypot(gx - self.x, gy - self.y)
            stop = self._must_stop_at(self.route_index)
            if dist < (POS_TOL if stop else LOOKAHEAD):
                self._arrived(now)
                continue
            sx, sy = self._leg_start
            lx, ly = gx - sx, gy - sy
            L = math.hypot(lx, ly)
            if L > 1e-9:
                ux, uy = lx / L, ly / L
                s = (self.x - sx) * ux + (self.y - sy) * uy
                s = min(max(s, 0.0) + LOOKAHEAD, L)
                cx, cy = sx + s * ux, sy + s * uy
            else:
                cx, cy = gx, gy
            if math.hypot(cx - self.x, cy - self.y) < 1e-6:
                cx, cy = gx, gy
            alpha = wrap(math.atan2(cy - self.y, cx - self.x) - self.theta)
            if abs(alpha) > TURN_IN_PLACE:
                return (0.0, self._turn_rate(alpha))
            vlim = sp.max_v
            if stop:
                vlim = min(vlim, math.sqrt(2.0 * 0.7 * sp.max_acc_v * max(dist - 0.5 * POS_TOL, 0.0)) + 0.02)
            v = vlim * (1.0 - abs(alpha) / TURN_IN_PLACE)
            return (v, _clip(K_HEADING * alpha, sp.max_w))
        return (0.0, 0.0)

    def _turn_rate(self, err):
        # Fastest turn that can still stop at the target angle.
        sp = self.spec
        wlim = min(sp.max_w, math.sqrt(2.0 * 0.7 * sp.max_acc_w * abs(err)))
        return math.copysign(min(wlim, max(K_HEADING * abs(err), 0.05)), err)

    # -------------------------------------------------------------- odometry
    def _normals(self):
        if self._nk + 2 > self._nbuf.size:
            self._nbuf = self.odom_rng.standard_normal(4096)
            self._nk = 0
        a, b = self._nbuf[self._nk], self._nbuf[self._nk + 1]
        self._nk += 2
        return a, b

    def measure_motion(self, d, dth, dt):
        """Apply the odometry noise model to a true increment and integrate it."""
        o = self.spec.odometry
        n1, n2 = self._normals()
        ad, ath = abs(d), abs(dth)
        dm = o.trans_scale * d
        thm = o.rot_scale * dth
        vt = o.alpha3 * ad + o.alpha4 * ath
        vr = o.alpha1 * ath + o.alpha2 * ad
        if vt > 0:
            dm += n1 * math.sqrt(vt)
        if vr > 0:
            thm += n2 * math.sqrt(vr)
        ox, oy, oth = arc(self.odom[0], self.odom[1], self.odom[2], dm, thm)
        self.odom = (ox, oy, wrap(oth))
        acc = self._odom_acc
        acc[0] += dm
        acc[1] += thm
        acc[2] += dt

    def take_odom_twist(self):
        """Measured (v, w) since the last call, and reset the accumulator."""
        d, dth, T = self._odom_acc
        self._odom_acc = [0.0, 0.0, 0.0]
        if T <= 0:
            return (0.0, 0.0)
        return (d / T, dth / T)
