"""The multi-robot simulator (a small Stage replacement), without ROS.

Typical use (what ``mrslam/nodes/sim_node.py`` does with rospy on top)::

    from mrslam.sim import Simulator, load_world, LaserScan, Odometry
    sim = Simulator(load_world("worlds/arena2.world.yaml"), seed=0)
    while not sim.mission_done():
        for msg in sim.step():             # advances sim.time by sim.dt
            if isinstance(msg, LaserScan): ...   # publish /<prefix>/base_scan
            else: ...                      # Odometry: /<prefix>/odom + tf odom->base_link
        truth = sim.robot_poses()          # {prefix: (x, y, theta)} map frame

Time: ``sim.time`` [s] starts at ``start_time`` (default 0) and advances by
the physics step ``dt`` (default 0.01 s) per ``step()``. Each robot's laser
and odometry fire at their own rates (``laser.rate``, ``odometry.rate`` in
the world file): a sample is due every period from ``start_time`` (the first
one at ``start_time + period``) and is emitted by the first ``step()`` that
reaches its due time, stamped with that step's time.

Lasers follow REP 117: ``ranges[i]`` is the range [m] of beam i at angle
``angle_min + i * angle_increment`` in the laser frame (counter-clockwise,
0 = the laser's x axis); ``+inf`` if nothing is within ``range_max``;
``-inf`` if the (noisy) reading is below ``range_min`` (too close to
measure). Gaussian noise (``noise_std``) is added to every hit before that
classification, so a hit near range_max can read +inf. For fault tests a
laser can also return NaN (invalid) on a random ``laser.nan_ratio`` of its
beams and a spurious +inf on ``laser.inf_ratio`` of them (own random stream).

Hold waypoints (``hold: true`` in the world file): the robot stays there after
the wait until ``release(prefix)`` (a release given earlier is kept for the
next hold); ``holding()`` lists the robots waiting so. Tests use them to
order events by conditions (e.g. "drive on once the maps are merged"). Walls (occupied map
cells) and the other robots' body circles are seen; a robot does not see
itself. All beams of a scan are cast from the pose at the stamp (no motion
distortion; ``time_increment`` is 0).

Frames (REP 105, names from the prefix): ``<prefix>/odom`` ->
``<prefix>/base_link`` (Odometry) -> ``<prefix>/base_laser_link`` (the
laser pose in the world file, ``RobotSpec.laser.pose``). The odom frame's
origin is the robot's start pose; ``robot_poses()`` / ``true_pose()`` are
ground truth in the map frame of the world (``sim.world.grid``).

Determinism: the same world, seed, dt and sequence of calls give identical
outputs. Each robot has its own numpy Generators (odometry, laser) derived
from ``SeedSequence(seed)`` by robot index, so one robot's noise does not
depend on the others' rates.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from mrslam.sim.raycast import ray_circles_uniform
from mrslam.sim.robot import Robot, arc, wrap

CMD_VEL_TIMEOUT = 0.5  # [s]


@dataclass
class LaserScan:
    """One scan, in sensor_msgs/LaserScan terms (REP 117 ranges)."""

    prefix: str
    stamp: float                 # [s] sim time
    frame_id: str                # <prefix>/base_laser_link
    angle_min: float             # [rad]
    angle_max: float             # [rad]
    angle_increment: float       # [rad]
    time_increment: float        # [s] (0: all beams at the stamp)
    scan_time: float             # [s] 1 / rate
    range_min: float             # [m]
    range_max: float             # [m]
    ranges: np.ndarray           # float32 [m], +inf / -inf per REP 117
    true_ranges: np.ndarray = field(repr=False, default=None)  # noise-free (float64, inf = no hit)


@dataclass
class Odometry:
    """One odometry sample, in nav_msgs/Odometry terms."""

    prefix: str
    stamp: float                 # [s]
    frame_id: str                # <prefix>/odom
    child_frame_id: str          # <prefix>/base_link
    x: float                     # [m] in the odom frame
    y: float                     # [m]
    theta: float                 # [rad], wrapped to [-pi, pi)
    v: float                     # [m/s] body-frame forward speed (measured)
    w: float                     # [rad/s] yaw rate (measured)

    @property
    def pose(self):
        return (self.x, self.y, self.theta)


class Simulator:
    """Steps all robots of a ``World`` in lock-step (see module docstring).

    Args:
        world: a ``World`` from ``load_world`` / ``parse_world``.
        seed: integer seed for all noise.
        start_time: initial sim time [s].
        dt: physics step [s] (must be <= the shortest sensor period).
    """

    def __init__(self, world, seed=0, start_time=0.0, dt=0.01):
        if not (dt > 0):
            raise ValueError("dt must be > 0, got %r" % dt)
        self.world = world
        self.dt = float(dt)
        self.start_time = float(start_time)
        self._ticks = 0
        seqs = np.random.SeedSequence(seed).spawn(len(world.robots))
        self.robots = {}
        for spec, ss in zip(world.robots, seqs):
            o, l, f = ss.spawn(3)     # children 0 and 1 as with spawn(2): same streams as before
            self.robots[spec.prefix] = Robot(spec, np.random.default_rng(o), np.random.default_rng(l))
            self.robots[spec.prefix].fault_rng = np.random.default_rng(f)
        self._order = list(self.robots.values())
        self._next_scan = {}
        self._next_odom = {}
        for r in self._order:
            if 1.0 / r.spec.laser.rate < self.dt - 1e-12 or 1.0 / r.spec.odometry.rate < self.dt - 1e-12:
                raise ValueError("%s: sensor rates must be <= 1/dt = %g Hz" % (r.prefix, 1.0 / self.dt))
            self._next_scan[r.prefix] = 1
            self._next_odom[r.prefix] = 1

    # ---------------------------------------------------------------- queries
    @property
    def time(self):
        """Current sim time [s]."""
        return self.start_time + self._ticks * self.dt

    @property
    def prefixes(self):
        return list(self.robots)

    def robot_poses(self):
        """Ground-truth poses {prefix: (x, y, theta)} in the map frame [m, m, rad]."""
        return {r.prefix: (r.x, r.y, wrap(r.theta)) for r in self._order}

    def true_pose(self, prefix):
        r = self.robots[prefix]
        return (r.x, r.y, wrap(r.theta))

    def ground_truth(self, prefix, frame_id="map"):
        """Ground truth as an ``Odometry`` in the world's map frame (like Stage's base_pose_ground_truth).

        Pose and body-frame twist are the true ones, without noise.
        """
        r = self.robots[prefix]
        return Odometry(prefix=prefix, stamp=self.time, frame_id=frame_id,
                        child_frame_id=prefix + "/base_link", x=r.x, y=r.y, theta=wrap(r.theta), v=r.v, w=r.w)

    def true_velocity(self, prefix):
        """Actual body-frame (v [m/s], w [rad/s])."""
        r = self.robots[prefix]
        return (r.v, r.w)

    def odom_origin(self, prefix):
        """Pose of <prefix>/odom in the map frame (= the start pose)."""
        return tuple(self.robots[prefix].spec.start)

    def route_done(self, prefix):
        """True once the robot has finished a non-looping route (always True without a route)."""
        return self.robots[prefix].route_state == "done"

    def mission_done(self):
        """True when every robot's route is done (looping routes never are)."""
        return all(r.route_state == "done" for r in self._order)

    # ---------------------------------------------------------------- control
    def set_cmd_vel(self, prefix, v, w, timeout=CMD_VEL_TIMEOUT, then="stop"):
        """Drive ``prefix`` at (v [m/s], w [rad/s]) for ``timeout`` [s] (clipped to its limits).

        Takes over from the route. After the timeout without a new command:
        ``then="stop"`` (default, a cmd_vel watchdog): the robot stops and
        stays stopped until ``resume_route(prefix)``; ``then="route"``: it
        resumes its route (robots without a route stop).
        """
        if prefix not in self.robots:
            raise KeyError("unknown robot %r (have %s)" % (prefix, ", ".join(self.robots)))
        if not (math.isfinite(v) and math.isfinite(w)):
            raise ValueError("cmd_vel must be finite, got (%r, %r)" % (v, w))
        self.robots[prefix].set_cmd_vel(v, w, self.time, timeout, then)

    def resume_route(self, prefix):
        """Hand ``prefix`` back to its route (from where it is, towards the current waypoint)."""
        self.robots[prefix].resume_route()

    def release(self, prefix):
        """Let ``prefix`` leave the hold waypoint it waits at (or the next one it reaches)."""
        if prefix not in self.robots:
            raise KeyError("unknown robot %r (have %s)" % (prefix, ", ".join(self.robots)))
        self.robots[prefix].release()

    def holding(self):
        """Prefixes of the robots waiting at a hold waypoint for ``release``."""
        return [r.prefix for r in self._order
                if r.holding and r.mode == "route" and r.route_state == "wait"]

    # -------------------------------------------------------------- stepping
    def step(self):
        """Advance by ``dt``; return the LaserScan/Odometry samples due at the new time."""
        now = self.time
        dt = self.dt
        caster = self.world.caster
        for r in self._order:
            sp = r.spec
            vd, wd = r.desired(now, dt)
            vd = max(-sp.max_v, min(sp.max_v, vd))
            wd = max(-sp.max_w, min(sp.max_w, wd))
            dv, dw = sp.max_acc_v * dt, sp.max_acc_w * dt
            v = r.v + max(-dv, min(dv, vd - r.v))
            w = r.w + max(-dw, min(dw, wd - r.w))
            nx, ny, nth = arc(r.x, r.y, r.theta, v * dt, w * dt)
            if v != 0.0 and not self._free(r, nx, ny, caster):
                nx, ny, nth = r.x, r.y, r.theta + w * dt
                v = 0.0
                r.blocked = True
            else:
                r.blocked = False
            r.x, r.y, r.theta = nx, ny, wrap(nth)
            r.v, r.w = v, w
            r.measure_motion(v * dt, w * dt, dt)
        self._ticks += 1
        t = self.time
        out = []
        eps = 1e-9
        for r in self._order:
            p = r.prefix
            k = self._next_scan[p]
            if t >= self.start_time + k / r.spec.laser.rate - eps:
                while t >= self.start_time + self._next_scan[p] / r.spec.laser.rate - eps:
                    self._next_scan[p] += 1
                out.append(self.scan(p))
            k = self._next_odom[p]
            if t >= self.start_time + k / r.spec.odometry.rate - eps:
                while t >= self.start_time + self._next_odom[p] / r.spec.odometry.rate - eps:
                    self._next_odom[p] += 1
                out.append(self.odometry(p))
        return out

    def run(self, duration):
        """Step for ``duration`` [s]; return all samples in order."""
        out = []
        n = int(round(duration / self.dt))
        for _ in range(n):
            out.extend(self.step())
        return out

    def _free(self, r, x, y, caster):
        if not caster.circle_free(x, y, r.spec.radius):
            return False
        for o in self._order:
            if o is r:
                continue
            dx, dy = x - o.x, y - o.y
            lim = r.spec.radius + o.spec.radius
            if dx * dx + dy * dy < lim * lim:
                # Allow moves that increase the separation (un-sticking).
                if dx * dx + dy * dy < (r.x - o.x) ** 2 + (r.y - o.y) ** 2:
                    return False
        return True

    # -------------------------------------------------------------- sensors
    def laser_pose(self, prefix):
        """Ground-truth pose of <prefix>/base_laser_link in the map frame."""
        r = self.robots[prefix]
        lx, ly, lth = r.spec.laser.pose
        c, s = math.cos(r.theta), math.sin(r.theta)
        return (r.x + c * lx - s * ly, r.y + s * lx + c * ly, wrap(r.theta + lth))

    def scan(self, prefix):
        """Take a laser scan of ``prefix`` now (draws laser noise)."""
        r = self.robots[prefix]
        L = r.spec.laser
        x, y, th = self.laser_pose(prefix)
        a0, inc, n = th + L.angle_min, L.angle_increment, L.beams
        if n == 1:
            inc = 1.0
        rng = self.world.caster.cast(x, y, a0, inc, n, L.range_max)
        others = [o for o in self._order if o is not r]
        if others:
            centers = [(o.x, o.y) for o in others]
            radii = [o.spec.radius for o in others]
            rng = np.minimum(rng, ray_circles_uniform(x, y, a0, inc, n, centers, radii, L.range_max))
        true = np.where(rng > L.range_max, np.inf, rng)
        # One draw per beam (also for misses, where inf + noise = inf) keeps
        # the noise stream independent of what the beams hit.
        meas = true + r.laser_rng.normal(0.0, L.noise_std, n) if L.noise_std > 0 else true
        meas = np.where(meas > L.range_max, np.inf, np.where(meas < L.range_min, -np.inf, meas))
        if L.nan_ratio > 0 or L.inf_ratio > 0:
            # fault injection (own stream, so the noise does not change): invalid readings and
            # spurious no-returns, e.g. a dark or glossy surface
            u = r.fault_rng.random(n)
            meas = np.where(u < L.nan_ratio, np.nan,
                            np.where(u < L.nan_ratio + L.inf_ratio, np.inf, meas))
        return LaserScan(prefix=prefix, stamp=self.time, frame_id=prefix + "/base_laser_link",
                         angle_min=L.angle_min, angle_max=L.angle_max, angle_increment=L.angle_increment,
                         time_increment=0.0, scan_time=1.0 / L.rate, range_min=L.range_min,
                         range_max=L.range_max, ranges=meas.astype(np.float32), true_ranges=true)

    def odometry(self, prefix):
        """The odometry sample of ``prefix`` now.

        The twist is the mean measured velocity since the previous sample,
        scheduled or on demand (an on-demand call restarts that average).
        """
        r = self.robots[prefix]
        v, w = r.take_odom_twist()
        x, y, th = r.odom
        return Odometry(prefix=prefix, stamp=self.time, frame_id=prefix + "/odom",
                        child_frame_id=prefix + "/base_link", x=x, y=y, theta=th, v=v, w=w)
