#!/usr/bin/env python3
"""Generate the bundled simulator worlds (deterministic) into worlds/.

    tools/make_worlds.py            # write worlds/*.pgm, *.yaml, *.world.yaml
    tools/make_worlds.py --check    # also simulate each mission and report
                                    # duration, pairwise meetings and coverage

Every world is drawn on a free canvas at RESOLUTION with rectangles of
obstacle (walls, desks, pillars), saved with ``mrslam.mapio.save_map`` and
described by a world YAML (format: ``mrslam.sim.world``, worlds/README.md).
"""

import argparse
import math
import os
import sys

import numpy as np
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))

from mrslam.mapio import FREE, OCCUPIED, Grid, save_map  # noqa: E402

RESOLUTION = 0.02  # [m/cell]
WALL = 0.10        # [m] outer wall thickness


class Canvas:
    def __init__(self, width, height):
        self.w, self.h = width, height
        self.data = np.full((int(round(height / RESOLUTION)), int(round(width / RESOLUTION))), FREE, np.int8)
        self.rect(0, 0, width, WALL)
        self.rect(0, height - WALL, width, height)
        self.rect(0, 0, WALL, height)
        self.rect(width - WALL, 0, width, height)

    def rect(self, x0, y0, x1, y1):
        """Fill [x0, x1] x [y0, y1] (m, map frame, origin at the lower-left corner)."""
        c0, c1 = int(round(x0 / RESOLUTION)), int(round(x1 / RESOLUTION))
        r0, r1 = int(round(y0 / RESOLUTION)), int(round(y1 / RESOLUTION))
        self.data[r0:r1, c0:c1] = OCCUPIED

    def box(self, cx, cy, sx, sy):
        self.rect(cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2)

    def grid(self):
        return Grid(self.data.copy(), RESOLUTION, (0.0, 0.0, 0.0))


def robot(prefix, x, y, theta_deg, route, **extra):
    d = {"prefix": prefix, "start": {"x": x, "y": y, "theta_deg": theta_deg}}
    d.update(extra)
    d["route"] = route
    return d


def park(x, y, theta_deg, wait):
    return {"x": x, "y": y, "theta_deg": theta_deg, "wait": wait}


# ------------------------------------------------------------------ worlds
def arena1():
    c = Canvas(4.0, 4.0)
    c.rect(2.7, 2.5, 3.3, 2.9)    # box
    c.rect(0.5, 2.4, 0.8, 2.7)    # pillar
    robots = [
        robot("robot_0", 1.0, 1.0, 90, [[1.2, 3.4], [2.3, 3.5], park(1.5, 2.0, 0, 10.0)]),
        robot("robot_1", 2.0, 1.0, 90, [[3.4, 1.0], [3.5, 2.1], park(2.8, 2.0, 180, 12.0)]),
    ]
    desc = ("4 x 4 m room with a box and a pillar. robot_0 and robot_1 start side by side, "
            "explore, and end parked facing each other 1.3 m apart.")
    return c, {"max_speed": {"v": 0.3, "w_deg": 90}}, robots, desc


def arena2():
    c = Canvas(13.0, 9.0)
    c.rect(1.2, 3.6, 1.8, 5.4)                    # teacher's desk
    for cx in (3.0, 5.0, 7.0, 9.0, 11.0):          # five columns of double desks
        c.rect(cx - 0.3, 1.5, cx + 0.3, 3.5)
        c.rect(cx - 0.3, 5.5, cx + 0.3, 7.5)
    c.box(6.0, 4.5, 0.3, 0.3)                      # free-standing pillars in the middle aisle
    c.box(10.0, 4.5, 0.3, 0.3)
    c.rect(3.85, WALL, 4.15, 0.4)                  # wall pillars
    c.rect(9.85, 8.6, 10.15, 9.0 - WALL)
    robots = [
        robot("robot_0", 0.8, 0.8, 90, [
            [0.8, 8.2], [4.0, 8.2], [4.0, 4.0], [2.25, 4.0], [2.25, 0.8], [4.0, 0.8],
            [4.0, 3.9], park(4.2, 4.5, 0, 20.0),
        ]),
        robot("robot_1", 6.0, 2.5, -90, [
            [6.0, 0.8], [8.0, 0.8], [8.0, 8.2], [6.0, 8.2], [6.0, 5.1], [5.5, 5.1],
            park(5.5, 4.5, 180, 40.0),
            [5.5, 4.0], park(9.3, 4.0, 0, 15.0),
        ]),
        robot("robot_2", 12.1, 8.2, 180, [
            [10.0, 8.2], [10.0, 5.0], [12.1, 5.0], [12.1, 0.8], [10.0, 0.8], [10.0, 3.0],
            park(10.8, 4.0, 180, 100.0),
        ]),
    ]
    desc = ("13 x 9 m classroom: five columns of double desks, a teacher's desk, two pillars in the "
            "middle aisle and two wall pillars. robot_0 explores the west, robot_1 the middle, robot_2 "
            "the east; robot_1 parks facing robot_0 (1.3 m, 15 s), then meets robot_2 in the middle "
            "aisle; robot_0 and robot_2 stay more than 5.8 m apart.")
    return c, {"max_speed": {"v": 0.3, "w_deg": 90}}, robots, desc


def meet3():
    c = Canvas(5.0, 5.0)
    c.rect(1.0, 3.3, 1.6, 3.9)
    c.rect(3.5, 1.0, 4.0, 1.5)
    c.box(2.5, 1.0, 0.3, 0.3)
    ctr = (2.5, 2.6)
    parks = []
    for a in (90.0, 210.0, 330.0):
        r = 0.7
        parks.append(park(round(ctr[0] + r * math.cos(math.radians(a)), 3),
                          round(ctr[1] + r * math.sin(math.radians(a)), 3), (a + 180.0) % 360 - 180, 15.0))
    robots = [
        robot("robot_0", 0.6, 0.6, 90, [[0.6, 2.5], [1.3, 2.6], parks[1]]),
        robot("robot_1", 4.4, 0.6, 90, [[4.4, 2.4], [3.7, 2.2], parks[2]]),
        robot("robot_2", 2.5, 4.4, 0, [[4.3, 4.4], [3.2, 3.9], parks[0]]),
    ]
    desc = ("5 x 5 m room; three robots start in three corners and park facing a common point "
            "(rendezvous of three).")
    return c, {"max_speed": {"v": 0.3, "w_deg": 90}}, robots, desc


def far_start():
    c = Canvas(10.0, 5.0)
    c.rect(4.0, WALL, 6.0, 4.0)          # solid block between the two rooms; corridor above it
    c.rect(1.6, 1.6, 2.2, 2.2)           # a box in each room
    c.rect(7.8, 1.6, 8.4, 2.2)
    robots = [
        robot("robot_0", 0.6, 0.6, 0, [[3.4, 0.6], [3.4, 3.4], [0.6, 3.4], [0.6, 4.45],
                                       park(4.2, 4.45, 0, 30.0)]),
        robot("robot_1", 9.4, 3.4, 180, [[6.6, 3.4], [6.6, 0.6], [9.4, 0.6], [9.4, 4.45],
                                         park(5.8, 4.45, 180, 20.0)]),
    ]
    desc = ("10 x 5 m, two rooms joined by a 0.9 m corridor along the north wall. The robots start "
            "8.8 m apart in opposite rooms (no line of sight), explore their own room and only meet "
            "at the end, parked facing each other in the corridor (1.6 m).")
    return c, {"max_speed": {"v": 0.3, "w_deg": 90}}, robots, desc


WORLDS = {"arena1": arena1, "arena2": arena2, "meet3": meet3, "far_start": far_start}


def write(name, outdir):
    canvas, defaults, robots, desc = WORLDS[name]()
    map_yaml = os.path.join(outdir, name + ".yaml")
    save_map(canvas.grid(), map_yaml)
    doc = {"description": desc, "map": name + ".yaml", "defaults": defaults, "robots": robots}
    path = os.path.join(outdir, name + ".world.yaml")
    with open(path, "w") as f:
        f.write("# mrslam simulator world (generated by tools/make_worlds.py; format: worlds/README.md)\n")
        f.write("# Map resolution %.3f m/cell, origin (0, 0) = lower-left corner. Angles: *_deg in degrees.\n"
                % RESOLUTION)
        yaml.safe_dump(doc, f, default_flow_style=None, sort_keys=False, width=100)
    return path


# ------------------------------------------------------------------- check
def check(path, max_time=600.0):
    """Simulate a world's mission (no noise) and print timing, meetings and coverage."""
    from mrslam.sim import Simulator, load_world, ray_circles
    world = load_world(path)
    for r in world.robots:
        r.laser.noise_std = 0.0
    sim = Simulator(world, seed=0)
    prefixes = sim.prefixes
    traj = {p: [] for p in prefixes}
    sees = {}
    mind = {}
    while not sim.mission_done() and sim.time < max_time:
        for m in sim.step():
            if hasattr(m, "ranges"):
                poses = sim.robot_poses()
                lx, ly, lth = sim.laser_pose(m.prefix)
                ang = lth + m.angle_min + m.angle_increment * np.arange(m.ranges.size)
                for q in prefixes:
                    if q == m.prefix:
                        continue
                    rq = ray_circles(lx, ly, ang, [poses[q][:2]], [world.robot(q).radius])
                    hit = np.isfinite(rq) & (m.true_ranges == rq)
                    if hit.sum() >= 3:
                        sees.setdefault((m.prefix, q), []).append(m.stamp)
        if sim._ticks % 50 == 0:
            poses = sim.robot_poses()
            for p in prefixes:
                traj[p].append(poses[p])
            for i, p in enumerate(prefixes):
                for q in prefixes[i + 1:]:
                    d = math.hypot(poses[p][0] - poses[q][0], poses[p][1] - poses[q][1])
                    mind[(p, q)] = min(mind.get((p, q), math.inf), d)
    print("%s: mission %.1f s%s" % (os.path.basename(path), sim.time,
                                    "" if sim.mission_done() else " (NOT finished)"))
    for p in prefixes:
        r = sim.robots[p]
        print("  %s: %s" % (p, ", ".join("wp%d@%.1f%s" % (i, t, "(park %.0fs)" % r.spec.route[i].wait
                                                            if r.spec.route[i].wait else "")
                                      for i, t in r.arrivals)))
    for (p, q), d in sorted(mind.items()):
        print("  min distance %s-%s: %.2f m" % (p, q, d))
    for (p, q), ts in sorted(sees.items()):
        print("  %s sees %s: %d scans, %.1f .. %.1f s" % (p, q, len(ts), ts[0], ts[-1]))
    print("  coverage (free cells within 5 m line of sight of a trajectory): %.1f %%"
          % (100 * coverage(world, traj)))


def coverage(world, traj, reach=5.0, n_beams=360):
    caster, grid = world.caster, world.grid
    seen = np.zeros(grid.data.shape, bool)
    res = grid.resolution
    ts = np.arange(0.0, reach, res / 2)
    for p, poses in traj.items():
        for (x, y, _) in poses[::2]:
            r = caster.cast(x, y, -math.pi, 2 * math.pi / n_beams, n_beams, reach)
            r = np.where(np.isfinite(r), r, reach)
            a = -math.pi + 2 * math.pi / n_beams * np.arange(n_beams)
            T = np.minimum(ts[None, :], r[:, None])
            cx = ((x + T * np.cos(a)[:, None] - grid.origin[0]) / res).astype(int)
            cy = ((y + T * np.sin(a)[:, None] - grid.origin[1]) / res).astype(int)
            ok = (cx >= 0) & (cx < grid.width) & (cy >= 0) & (cy < grid.height)
            seen[cy[ok], cx[ok]] = True
    free = ~caster.occupied
    return float((seen & free).sum()) / float(free.sum())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(ROOT, "worlds"))
    ap.add_argument("--check", action="store_true", help="simulate the missions and report")
    ap.add_argument("names", nargs="*", default=list(WORLDS))
    args = ap.parse_args()
    for name in args.names:
        path = write(name, args.out)
        print("wrote", path)
        if args.check:
            check(path)


if __name__ == "__main__":
    main()
