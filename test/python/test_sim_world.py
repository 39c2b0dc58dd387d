"""World file loading and validation (mrslam.sim.world)."""

import math
import os

import numpy as np
import pytest
import yaml

from mrslam.mapio import Grid, save_map
from mrslam.sim import WorldError, load_world

WORLDS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "worlds")
RES = 0.02


def write_world(tmp_path, robots, boxes=(), name="w", extra=None, save=True):
    d = np.zeros((150, 200), np.int8)                  # 4 x 3 m
    d[:5, :] = d[-5:, :] = d[:, :5] = d[:, -5:] = 100
    for x0, y0, x1, y1 in boxes:
        d[int(y0 / RES):int(y1 / RES), int(x0 / RES):int(x1 / RES)] = 100
    if save:
        save_map(Grid(d, RES, (0.0, 0.0, 0.0)), str(tmp_path / (name + ".yaml")))
    doc = {"map": name + ".yaml", "robots": robots}
    doc.update(extra or {})
    path = tmp_path / (name + ".world.yaml")
    path.write_text(yaml.safe_dump(doc))
    return str(path)


def r0(**kw):
    d = {"prefix": "robot_0", "start": {"x": 1.0, "y": 1.0, "theta_deg": 90}}
    d.update(kw)
    return d


def expect_error(path, *fragments):
    with pytest.raises(WorldError) as ei:
        load_world(path)
    msg = str(ei.value)
    assert path in msg, msg
    for f in fragments:
        assert f in msg, msg
    return msg


@pytest.mark.parametrize("name", ["arena1", "arena2", "meet3", "far_start"])
def test_bundled_worlds_load(name):
    w = load_world(os.path.join(WORLDS, name + ".world.yaml"))
    assert w.grid.resolution == pytest.approx(RES)
    assert len(set(w.prefixes)) == len(w.robots) >= 2
    for r in w.robots:
        assert r.route, r.prefix
        assert r.laser.beams == 683 and r.laser.fov == pytest.approx(math.radians(240))


def test_arena1_starts_as_specified():
    w = load_world(os.path.join(WORLDS, "arena1.world.yaml"))
    assert w.prefixes == ["robot_0", "robot_1"]
    assert w.robot("robot_0").start == pytest.approx((1.0, 1.0, math.pi / 2))
    assert w.robot("robot_1").start == pytest.approx((2.0, 1.0, math.pi / 2))
    assert w.grid.origin == (0.0, 0.0, 0.0)


def test_defaults_and_units(tmp_path):
    p = write_world(tmp_path, [r0(route=[[1.0, 2.0], {"x": 2.0, "y": 2.0, "wait": 3, "theta": 1.0}],
                                  laser={"fov": math.pi, "beams": 181},
                                  max_speed={"w_deg": 45})],
                    extra={"defaults": {"radius": 0.15, "odometry": {"alpha3": 0.0}}})
    r = load_world(p).robots[0]
    assert r.radius == 0.15 and r.odometry.alpha3 == 0.0 and r.odometry.alpha1 == 0.001
    assert r.start[2] == pytest.approx(math.pi / 2)
    assert r.max_w == pytest.approx(math.radians(45))
    assert r.laser.angle_increment == pytest.approx(math.pi / 180)
    assert r.route[1].wait == 3 and r.route[1].theta == 1.0 and r.route[0].theta is None


def test_missing_image(tmp_path):
    p = write_world(tmp_path, [r0()])
    os.remove(str(tmp_path / "w.pgm"))
    expect_error(p, "map", "image")


def test_missing_map_file(tmp_path):
    p = write_world(tmp_path, [r0()], save=False)
    expect_error(p, "map", "no such map file")


def test_unreadable_world_file(tmp_path):
    expect_error(str(tmp_path / "nope.world.yaml"), "cannot read")


def test_robot_starting_in_wall(tmp_path):
    p = write_world(tmp_path, [r0()], boxes=[(0.9, 0.9, 1.1, 1.1)])
    expect_error(p, "robots[0] (robot_0).start", "overlaps a wall")


def test_robot_circle_overlapping_wall(tmp_path):
    # Centre in free space, 0.1 m from a wall: the 0.18 m body overlaps it.
    p = write_world(tmp_path, [r0(start={"x": 1.0, "y": 0.2, "theta": 0})])
    expect_error(p, "robots[0] (robot_0).start", "radius 0.180")


@pytest.mark.parametrize("route,frag", [
    ("north", "route: expected a list"),
    ([[1.0]], "route[0]: expected a pair of numbers"),
    ([[1.0, 2.0, 3.0]], "route[0]: expected a pair"),
    ([["a", 2.0]], "route[0]: expected a pair"),
    ([[1.0, 2.0], 7], "route[1]: expected a pair"),
    ([{"x": 1.0}], "route[0]: missing field 'y'"),
    ([{"x": 1.0, "y": 2.0, "speed": 3}], "route[0]: unknown field(s) speed"),
    ([{"x": 1.0, "y": 2.0, "wait": -1}], "route[0].wait: must be >= 0"),
    ([[1.0, 2.0], [9.0, 1.0]], "route[1]: waypoint (9.000, 1.000) is outside the map"),
    ([[1.0, 2.0], [3.0, 2.0]], "route[1]: waypoint (3.000, 2.000) is inside a wall"),
    ([[3.0, 1.0], [3.0, 2.6]],
     "route[1]: the leg from route[0] (3.000, 1.000) to (3.000, 2.600) runs into a wall"),
])
def test_malformed_route(tmp_path, route, frag):
    p = write_world(tmp_path, [r0(route=route)], boxes=[(2.8, 1.8, 3.2, 2.2)])
    expect_error(p, "robots[0] (robot_0).route", frag)


def test_duplicate_prefix(tmp_path):
    p = write_world(tmp_path, [r0(), r0(start={"x": 2.0, "y": 1.0, "theta": 0})])
    expect_error(p, "robots[1].prefix", "duplicate prefix 'robot_0'")


def test_robots_overlapping_at_start(tmp_path):
    p = write_world(tmp_path, [r0(), {"prefix": "robot_1", "start": {"x": 1.2, "y": 1.0, "theta": 0}}])
    expect_error(p, "robots[1] (robot_1).start", "overlaps robot_0")


@pytest.mark.parametrize("robot,frag", [
    ({"start": {"x": 1, "y": 1, "theta": 0}}, "robots[0]: missing field 'prefix'"),
    ({"prefix": "robot_0"}, "robots[0] (robot_0): missing field 'start'"),
    ({"prefix": "robot_0", "start": {"x": 1, "y": 1}}, "start: missing field 'theta' (rad) or 'theta_deg'"),
    ({"prefix": "robot_0", "start": {"x": 1, "y": 1, "theta": 0, "theta_deg": 0}}, "not both"),
    ({"prefix": "robot 0", "start": {"x": 1, "y": 1, "theta": 0}}, "robots[0].prefix: expected a ROS name"),
    ({"prefix": "robot_0", "start": {"x": 1, "y": 1, "theta": 0}, "radius": -1}, "radius: must be > 0"),
    ({"prefix": "robot_0", "start": {"x": 1, "y": 1, "theta": 0}, "laser": {"beams": 0}}, "laser.beams"),
    ({"prefix": "robot_0", "start": {"x": 1, "y": 1, "theta": 0}, "laser": {"range_max": 0.01}},
     "laser.range_max: must be > range_min"),
    ({"prefix": "robot_0", "start": {"x": 1, "y": 1, "theta": 0}, "wheels": 2}, "unknown field(s) wheels"),
])
def test_bad_robot_fields(tmp_path, robot, frag):
    p = write_world(tmp_path, [robot])
    expect_error(p, frag)


def test_missing_top_level_fields(tmp_path):
    p = tmp_path / "x.world.yaml"
    p.write_text("robots: []\n")
    expect_error(str(p), "missing field 'map'")
    write_world(tmp_path, [r0()])
    p.write_text("map: w.yaml\n")
    expect_error(str(p), "missing field 'robots'")
    p.write_text("map: w.yaml\nrobots: []\n")
    expect_error(str(p), "robots: expected a non-empty list")
