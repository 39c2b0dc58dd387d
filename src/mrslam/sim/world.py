"""Simulator world files: a map_server map plus a list of robots.

A world is two files next to each other:

* a map_server map (``NAME.yaml`` + ``NAME.pgm``: ``image``, ``resolution``,
  ``origin``, ``negate``, ``occupied_thresh``, ``free_thresh``), read with
  ``mrslam.mapio.load_map``. Occupied cells are walls; free and unknown cells
  are drivable and transparent. The origin yaw must be 0.
* a world YAML (``NAME.world.yaml``)::

    map: arena1.yaml            # map_server YAML, relative to this file
    description: free text      # optional
    defaults:                   # optional, deep-merged under every robot
      radius: 0.18
    robots:
      - prefix: robot_0         # unique; names topics and frames (robot_0/odom ...)
        start: {x: 1.0, y: 1.0, theta_deg: 90}   # map frame [m], heading
        radius: 0.18            # body circle [m], seen by the other lasers
        max_speed: {v: 0.4, w_deg: 90}           # |v| [m/s], |w| [rad/s or deg/s]
        max_accel: {v: 1.0, w_deg: 360}          # [m/s^2], [rad/s^2 or deg/s^2]
        laser:                  # all optional; defaults: Hokuyo URG-04LX-like
          fov_deg: 240          # field of view, centred on the laser's x axis
          beams: 683            # angle_increment = fov / (beams - 1)
          range_min: 0.02       # [m]
          range_max: 5.6        # [m]
          rate: 10.0            # [Hz]
          noise_std: 0.01       # Gaussian range noise sigma [m]
          pose: {x: 0.0, y: 0.0, theta_deg: 0}   # laser in base_link
          nan_ratio: 0.0        # fault injection: fraction of beams that read NaN (REP 117 invalid)
          inf_ratio: 0.0        # fault injection: fraction of beams that read +inf (no return)
        odometry:               # all optional
          rate: 50.0            # [Hz] Odometry samples
          alpha1: 0.001         # rot  variance growth per |rot|   [rad^2/rad]
          alpha2: 0.0005        # rot  variance growth per |trans| [rad^2/m]
          alpha3: 0.0005        # trans variance growth per |trans| [m^2/m]
          alpha4: 0.0001        # trans variance growth per |rot|   [m^2/rad]
        route:                  # optional; followed from t = 0
          - [2.0, 1.0]                       # waypoint [x, y] in m
          - {x: 2.0, y: 3.0, wait: 5.0, theta_deg: 180}  # wait [s] after turning to theta
          - {x: 3.0, y: 3.0, hold: true}     # then stay until Simulator.release(prefix)
        loop: false             # repeat the route forever

Angles: every angle field ``NAME`` is in radians and may instead be given as
``NAME_deg`` in degrees (never both): ``theta`` / ``theta_deg``, ``fov`` /
``fov_deg``, ``w`` / ``w_deg``. Internally everything is SI (m, s, rad).

The odometry noise model (see ``mrslam.sim.robot``) plays the role of amcl's
``odom_alpha1..4`` (rotation from rotation, rotation from translation,
translation from translation, translation from rotation), but as variance
*growth rates*: the error variance of a motion grows linearly with the
distance / angle driven, so the drift does not depend on the physics step or
the odometry rate. Optional ``trans_scale`` / ``rot_scale`` (default 1.0) add
a systematic (calibration) error.

Validation happens in ``load_world`` / ``parse_world`` before anything
runs; every problem raises ``WorldError`` (a ``ValueError``) whose message
names the file and the field, e.g.
``worlds/x.world.yaml: robots[1] (robot_1).route[2]: waypoint (9.0, 1.0) is outside the map``.
Checked: missing/invalid map (image, fields), missing fields, types, unknown
keys, duplicate prefixes, a start pose whose body circle overlaps an obstacle
or leaves the map, robots overlapping at the start, waypoints that are not
``[x, y]`` pairs or ``{x, y, ...}`` mappings, waypoints outside the map or
whose body circle overlaps a wall, and route legs along which the body would
sweep through a wall (checked every quarter radius).
"""

import copy
import math
import os
from dataclasses import dataclass, field

import yaml

from mrslam.mapio import MapFormatError, load_map
from mrslam.sim.raycast import GridRayCaster


class WorldError(ValueError):
    """A world file is missing or invalid; the message names the file and field."""


# ----------------------------------------------------------------- data model
@dataclass
class LaserSpec:
    """Laser range finder model (REP 117 conventions, see ``Simulator``)."""

    fov: float = math.radians(240.0)      # [rad]
    beams: int = 683
    range_min: float = 0.02               # [m]
    range_max: float = 5.6                # [m]
    rate: float = 10.0                    # [Hz]
    noise_std: float = 0.01               # [m]
    pose: tuple = (0.0, 0.0, 0.0)         # (x [m], y [m], theta [rad]) in base_link
    nan_ratio: float = 0.0                # fault injection: fraction of beams reading NaN (invalid)
    inf_ratio: float = 0.0                # fault injection: fraction of beams reading +inf (no return)

    @property
    def angle_min(self):
        return -0.5 * self.fov

    @property
    def angle_max(self):
        return 0.5 * self.fov

    @property
    def angle_increment(self):
        return self.fov / (self.beams - 1) if self.beams > 1 else 0.0


@dataclass
class OdomSpec:
    """Odometry rate and noise (variance growth rates, see module docstring)."""

    rate: float = 50.0                    # [Hz]
    alpha1: float = 0.001                 # rot from rot     [rad^2 / rad]
    alpha2: float = 0.0005                # rot from trans   [rad^2 / m]
    alpha3: float = 0.0005                # trans from trans [m^2 / m]
    alpha4: float = 0.0001                # trans from rot   [m^2 / rad]
    trans_scale: float = 1.0              # systematic scale of measured translation
    rot_scale: float = 1.0                # systematic scale of measured rotation


@dataclass
class Waypoint:
    x: float                              # [m] map frame
    y: float                              # [m]
    wait: float = 0.0                     # [s] to stay after arriving (and turning)
    theta: float = None                   # [rad] heading to turn to on arrival, or None
    hold: bool = False                    # after the wait, stay until Simulator.release(prefix)


@dataclass
class RobotSpec:
    prefix: str
    start: tuple                          # (x [m], y [m], theta [rad]) in the map frame
    radius: float = 0.18                  # [m]
    max_v: float = 0.4                    # [m/s]
    max_w: float = math.radians(90.0)     # [rad/s]
    max_acc_v: float = 1.0                # [m/s^2]
    max_acc_w: float = math.radians(360.0)  # [rad/s^2]
    laser: LaserSpec = field(default_factory=LaserSpec)
    odometry: OdomSpec = field(default_factory=OdomSpec)
    route: list = field(default_factory=list)   # of Waypoint
    loop: bool = False


@dataclass
class World:
    """A loaded, validated world.

    Attributes:
        grid: the ``mrslam.mapio.Grid`` (nav_msgs/OccupancyGrid conventions).
        robots: list of ``RobotSpec`` in file order.
        caster: the ``GridRayCaster`` for ``grid`` (collision and lasers).
        path: the world YAML path ('' if built in memory).
        map_path: the map YAML path.
    """

    grid: object
    robots: list
    caster: object
    path: str = ""
    map_path: str = ""

    def robot(self, prefix):
        for r in self.robots:
            if r.prefix == prefix:
                return r
        raise KeyError(prefix)

    @property
    def prefixes(self):
        return [r.prefix for r in self.robots]


# -------------------------------------------------------------------- parsing
class _Ctx:
    """Builds error messages: '<file>: <field path>: <problem>'."""

    def __init__(self, path):
        self.path = path or "<world>"

    def err(self, where, msg):
        return WorldError("%s: %s: %s" % (self.path, where, msg) if where else "%s: %s" % (self.path, msg))


def _num(ctx, where, v, positive=False, nonneg=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ctx.err(where, "expected a number, got %r" % (v,))
    v = float(v)
    if not math.isfinite(v):
        raise ctx.err(where, "must be finite, got %r" % v)
    if positive and v <= 0:
        raise ctx.err(where, "must be > 0, got %r" % v)
    if nonneg and v < 0:
        raise ctx.err(where, "must be >= 0, got %r" % v)
    return v


def _angle(ctx, where, d, name, required=False, default=None, positive=False):
    """Read angle ``name`` [rad] or ``name_deg`` [deg] from mapping d."""
    has_r, has_d = name in d, (name + "_deg") in d
    if has_r and has_d:
        raise ctx.err(where, "give either '%s' (rad) or '%s_deg' (deg), not both" % (name, name))
    if has_d:
        return math.radians(_num(ctx, "%s.%s_deg" % (where, name), d[name + "_deg"], positive=positive))
    if has_r:
        return _num(ctx, "%s.%s" % (where, name), d[name], positive=positive)
    if required:
        raise ctx.err(where, "missing field '%s' (rad) or '%s_deg' (deg)" % (name, name))
    return default


def _mapping(ctx, where, v, allowed):
    if not isinstance(v, dict):
        raise ctx.err(where, "expected a mapping, got %r" % (v,))
    extra = sorted(set(map(str, v)) - set(allowed))
    if extra:
        raise ctx.err(where, "unknown field(s) %s (allowed: %s)"
                      % (", ".join(extra), ", ".join(sorted(allowed))))
    return v


def _xy_theta(ctx, where, v, need_theta):
    d = _mapping(ctx, where, v, {"x", "y", "theta", "theta_deg"})
    for k in ("x", "y"):
        if k not in d:
            raise ctx.err(where, "missing field '%s'" % k)
    x = _num(ctx, where + ".x", d["x"])
    y = _num(ctx, where + ".y", d["y"])
    th = _angle(ctx, where, d, "theta", required=need_theta, default=0.0)
    return (x, y, th)


def _deep_merge(base, over):
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


_ROBOT_KEYS = {"prefix", "start", "radius", "max_speed", "max_accel", "laser", "odometry", "route", "loop"}
_LASER_KEYS = {"fov", "fov_deg", "beams", "range_min", "range_max", "rate", "noise_std", "pose",
               "nan_ratio", "inf_ratio"}
_ODOM_KEYS = {"rate", "alpha1", "alpha2", "alpha3", "alpha4", "trans_scale", "rot_scale"}


def _parse_laser(ctx, where, d):
    d = _mapping(ctx, where, d, _LASER_KEYS)
    spec = LaserSpec()
    spec.fov = _angle(ctx, where, d, "fov", default=spec.fov, positive=True)
    if spec.fov > 2 * math.pi + 1e-9:
        raise ctx.err(where + ".fov", "must be <= 360 deg")
    if "beams" in d:
        b = d["beams"]
        if isinstance(b, bool) or not isinstance(b, int) or b < 1:
            raise ctx.err(where + ".beams", "expected an integer >= 1, got %r" % (b,))
        spec.beams = b
    for k in ("range_min", "range_max", "rate", "noise_std"):
        if k in d:
            setattr(spec, k, _num(ctx, "%s.%s" % (where, k), d[k],
                                  positive=k in ("range_max", "rate"), nonneg=True))
    for k in ("nan_ratio", "inf_ratio"):
        if k in d:
            v = _num(ctx, "%s.%s" % (where, k), d[k], nonneg=True)
            if v > 1.0:
                raise ctx.err("%s.%s" % (where, k), "must be a fraction in [0, 1], got %g" % v)
            setattr(spec, k, v)
    if spec.nan_ratio + spec.inf_ratio > 1.0:
        raise ctx.err(where, "nan_ratio + inf_ratio must be <= 1, got %g"
                      % (spec.nan_ratio + spec.inf_ratio))
    if spec.range_max <= spec.range_min:
        raise ctx.err(where + ".range_max", "must be > range_min (%g), got %g"
                      % (spec.range_min, spec.range_max))
    if "pose" in d:
        spec.pose = _xy_theta(ctx, where + ".pose", d["pose"], need_theta=False)
    return spec


def _parse_odom(ctx, where, d):
    d = _mapping(ctx, where, d, _ODOM_KEYS)
    spec = OdomSpec()
    for k in _ODOM_KEYS:
        if k in d:
            setattr(spec, k, _num(ctx, "%s.%s" % (where, k), d[k], positive=(k == "rate"), nonneg=True))
    return spec


def _parse_route(ctx, where, v):
    if not isinstance(v, list):
        raise ctx.err(where, "expected a list of waypoints [x, y] or {x, y, wait, theta_deg}, got %r" % (v,))
    out = []
    for i, w in enumerate(v):
        wh = "%s[%d]" % (where, i)
        if isinstance(w, (list, tuple)):
            if len(w) != 2 or any(isinstance(c, bool) or not isinstance(c, (int, float)) for c in w):
                raise ctx.err(wh, "expected a pair of numbers [x, y], got %r" % (w,))
            out.append(Waypoint(_num(ctx, wh, w[0]), _num(ctx, wh, w[1])))
        elif isinstance(w, dict):
            d = _mapping(ctx, wh, w, {"x", "y", "wait", "theta", "theta_deg", "hold"})
            for k in ("x", "y"):
                if k not in d:
                    raise ctx.err(wh, "missing field '%s'" % k)
            hold = d.get("hold", False)
            if not isinstance(hold, bool):
                raise ctx.err(wh + ".hold", "expected true or false, got %r" % (hold,))
            out.append(Waypoint(_num(ctx, wh + ".x", d["x"]), _num(ctx, wh + ".y", d["y"]),
                                _num(ctx, wh + ".wait", d.get("wait", 0.0), nonneg=True),
                                _angle(ctx, wh, d, "theta"), hold))
        else:
            raise ctx.err(wh, "expected a pair of numbers [x, y] or a mapping {x, y, wait, theta_deg}, "
                          "got %r" % (w,))
    return out


def _parse_robot(ctx, where, d):
    d = _mapping(ctx, where, d, _ROBOT_KEYS)
    if "prefix" not in d:
        raise ctx.err(where, "missing field 'prefix'")
    prefix = d["prefix"]
    if not isinstance(prefix, str) or not prefix or not all(c.isalnum() or c == "_" for c in prefix) \
            or not prefix[0].isalpha():
        raise ctx.err(where + ".prefix", "expected a ROS name like robot_0, got %r" % (prefix,))
    where = "%s (%s)" % (where, prefix)
    if "start" not in d:
        raise ctx.err(where, "missing field 'start'")
    r = RobotSpec(prefix=prefix, start=_xy_theta(ctx, where + ".start", d["start"], need_theta=True))
    if "radius" in d:
        r.radius = _num(ctx, where + ".radius", d["radius"], positive=True)
    if "max_speed" in d:
        m = _mapping(ctx, where + ".max_speed", d["max_speed"], {"v", "w", "w_deg"})
        if "v" in m:
            r.max_v = _num(ctx, where + ".max_speed.v", m["v"], positive=True)
        r.max_w = _angle(ctx, where + ".max_speed", m, "w", default=r.max_w, positive=True)
    if "max_accel" in d:
        m = _mapping(ctx, where + ".max_accel", d["max_accel"], {"v", "w", "w_deg"})
        if "v" in m:
            r.max_acc_v = _num(ctx, where + ".max_accel.v", m["v"], positive=True)
        r.max_acc_w = _angle(ctx, where + ".max_accel", m, "w", default=r.max_acc_w, positive=True)
    if "laser" in d:
        r.laser = _parse_laser(ctx, where + ".laser", d["laser"])
    if "odometry" in d:
        r.odometry = _parse_odom(ctx, where + ".odometry", d["odometry"])
    if "route" in d and d["route"] is not None:
        r.route = _parse_route(ctx, where + ".route", d["route"])
    if "loop" in d:
        if not isinstance(d["loop"], bool):
            raise ctx.err(where + ".loop", "expected true or false, got %r" % (d["loop"],))
        r.loop = d["loop"]
    r._where = where
    return r


def _check_geometry(ctx, caster, robots):
    """Start poses and routes against the map and each other."""
    for r in robots:
        w = r._where
        x, y, _ = r.start
        if not caster.is_inside(x, y):
            raise ctx.err(w + ".start", "(%.3f, %.3f) is outside the map" % (x, y))
        if not caster.circle_free(x, y, r.radius):
            raise ctx.err(w + ".start", "the body circle (radius %.3f m) at (%.3f, %.3f) overlaps a wall "
                          "or the map edge" % (r.radius, x, y))
        prev = (x, y)
        for i, p in enumerate(r.route):
            wh = "%s.route[%d]" % (w, i)
            if not caster.is_inside(p.x, p.y):
                raise ctx.err(wh, "waypoint (%.3f, %.3f) is outside the map" % (p.x, p.y))
            if not caster.circle_free(p.x, p.y, r.radius):
                raise ctx.err(wh, "waypoint (%.3f, %.3f) is inside a wall (the body circle of radius %.3f m "
                              "overlaps an obstacle)" % (p.x, p.y, r.radius))
            bad = _sweep_blocked(caster, prev, (p.x, p.y), r.radius)
            if bad is not None:
                frm = "start" if i == 0 else "route[%d]" % (i - 1)
                raise ctx.err(wh, "the leg from %s (%.3f, %.3f) to (%.3f, %.3f) runs into a wall near "
                              "(%.3f, %.3f)" % (frm, prev[0], prev[1], p.x, p.y, bad[0], bad[1]))
            prev = (p.x, p.y)
        if r.loop and r.route:
            bad = _sweep_blocked(caster, prev, (r.route[0].x, r.route[0].y), r.radius)
            if bad is not None:
                raise ctx.err(w + ".loop", "the closing leg from the last waypoint to route[0] runs into a "
                              "wall near (%.3f, %.3f)" % bad)
    for i, a in enumerate(robots):
        for b in robots[i + 1:]:
            d = math.hypot(a.start[0] - b.start[0], a.start[1] - b.start[1])
            if d < a.radius + b.radius:
                raise ctx.err(b._where + ".start", "overlaps %s's body at the start (centres %.3f m apart, "
                              "radii %.3f + %.3f)" % (a.prefix, d, a.radius, b.radius))


def _sweep_blocked(caster, p, q, radius):
    """First point along segment p->q where the body circle hits a wall, or None."""
    L = math.hypot(q[0] - p[0], q[1] - p[1])
    n = max(int(math.ceil(L / (0.25 * radius))), 1)
    for k in range(n + 1):
        s = k / n
        x, y = p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1])
        if not caster.circle_free(x, y, radius):
            return (x, y)
    return None


def parse_world(doc, path="", grid=None):
    """Validate a world document (the parsed YAML mapping) and build a ``World``.

    Args:
        doc: the world mapping (see module docstring).
        path: the world file's path, for messages and to resolve ``map``.
        grid: an already loaded ``Grid`` to use instead of the ``map`` field.

    Raises:
        WorldError: naming ``path`` and the offending field.
    """
    ctx = _Ctx(path)
    if not isinstance(doc, dict):
        raise ctx.err("", "expected a mapping with 'map' and 'robots'")
    _mapping(ctx, "(top level)", doc, {"map", "robots", "defaults", "name", "description"})
    map_path = ""
    if grid is None:
        if "map" not in doc:
            raise ctx.err("", "missing field 'map' (map_server YAML, relative to the world file)")
        if not isinstance(doc["map"], str):
            raise ctx.err("map", "expected a file name, got %r" % (doc["map"],))
        map_path = os.path.join(os.path.dirname(os.path.abspath(path)) if path else os.getcwd(), doc["map"])
        if not os.path.isfile(map_path):
            raise ctx.err("map", "no such map file %s" % map_path)
        try:
            grid = load_map(map_path)
        except MapFormatError as e:
            raise ctx.err("map", str(e)) from e
    if abs(grid.origin[2]) > 1e-9:
        raise ctx.err("map", "the map origin yaw must be 0 (got %r rad)" % grid.origin[2])
    defaults = doc.get("defaults", {}) or {}
    if not isinstance(defaults, dict):
        raise ctx.err("defaults", "expected a mapping, got %r" % (defaults,))
    robots_doc = doc.get("robots")
    if robots_doc is None:
        raise ctx.err("", "missing field 'robots'")
    if not isinstance(robots_doc, list) or not robots_doc:
        raise ctx.err("robots", "expected a non-empty list of robots")
    robots, seen = [], {}
    for i, rd in enumerate(robots_doc):
        where = "robots[%d]" % i
        if not isinstance(rd, dict):
            raise ctx.err(where, "expected a mapping, got %r" % (rd,))
        r = _parse_robot(ctx, where, _deep_merge(defaults, rd))
        if r.prefix in seen:
            raise ctx.err(where + ".prefix", "duplicate prefix %r (also robots[%d])"
                          % (r.prefix, seen[r.prefix]))
        seen[r.prefix] = i
        robots.append(r)
    caster = GridRayCaster(grid)
    _check_geometry(ctx, caster, robots)
    for r in robots:
        del r._where
    return World(grid=grid, robots=robots, caster=caster, path=path, map_path=map_path)


def load_world(path):
    """Load and validate a world YAML file (see module docstring).

    Raises:
        WorldError: missing or invalid file, naming the file and the field.
    """
    try:
        with open(path) as f:
            doc = yaml.safe_load(f)
    except OSError as e:
        raise WorldError("%s: cannot read world file: %s" % (path, e.strerror)) from e
    except yaml.YAMLError as e:
        raise WorldError("%s: not valid YAML: %s" % (path, e)) from e
    return parse_world(doc, path=path)


def _stacks_that_fit(prefixes):
    """How many of robot_0, robot_1, ... (in that order) ``prefixes`` has."""
    n = 0
    while "robot_%d" % n in prefixes:
        n += 1
    return n


def team_mismatch(world, count, table_prefixes=None, table_source="robots_file"):
    """Why robot stacks ``robot_0`` .. ``robot_(count-1)`` (team_sim.launch) do not fit, or None.

    Every stack needs a simulated robot of its prefix in ``world`` and an entry in the robot
    table (``table_prefixes``, None: not checked).
    """
    count = int(count)
    if count <= 0:
        return None
    stacks = ["robot_%d" % i for i in range(count)]
    name = world.path or "<world>"
    have = ", ".join(world.prefixes)
    missing = [p for p in stacks if p not in world.prefixes]
    if missing:
        return ("robots:=%d starts the robot stacks %s but world %s has %d robots (%s): %s would have no "
                "simulated robot; pass robots:=%d or fewer"
                % (count, ", ".join(stacks), name, len(world.robots), have, ", ".join(missing),
                   _stacks_that_fit(world.prefixes)))
    if table_prefixes is not None:
        untabled = [p for p in stacks if p not in table_prefixes]
        if untabled:
            return ("robots:=%d starts the robot stacks %s but %s lists only %s: %s would have no address; "
                    "pass robots:=%d or fewer, or a robots_file with more entries"
                    % (count, ", ".join(stacks), table_source, ", ".join(table_prefixes),
                       ", ".join(untabled), _stacks_that_fit(table_prefixes)))
    return None
