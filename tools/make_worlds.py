#!/usr/bin/env python3
"""Generate the bundled simulator worlds (deterministic) into worlds/.

    tools/make_worlds.py            # write worlds/*.pgm, *.yaml, *.world.yaml
    tools/make_worlds.py --check    # also simulate each mission and report duration,
                                    # pairwise meetings, map overlap, radio and coverage

Every world is drawn on a free canvas at RESOLUTION with obstacles (walls,
furniture, pillars: rectangles, discs, rotated boxes; closed rooms whose
inside is unknown), saved with ``mrslam.mapio.save_map`` and described by a
world YAML (format: ``mrslam.sim.world``, worlds/README.md). The rooms are
furnished asymmetrically on purpose (see worlds/README.md): a room that looks
the same turned by 180 deg makes map alignment ambiguous. Randomness (desk
jitter) comes from fixed seeds, so the output is byte-identical on every run.
"""

import argparse
import math
import os
import sys

import numpy as np
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))

from mrslam.mapio import FREE, OCCUPIED, UNKNOWN, Grid, save_map  # noqa: E402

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

    def rect(self, x0, y0, x1, y1, value=OCCUPIED):
        """Fill [x0, x1] x [y0, y1] (m, map frame, origin at the lower-left corner) with value."""
        c0, c1 = int(round(x0 / RESOLUTION)), int(round(x1 / RESOLUTION))
        r0, r1 = int(round(y0 / RESOLUTION)), int(round(y1 / RESOLUTION))
        self.data[r0:r1, c0:c1] = value

    def closed_room(self, x0, y0, x1, y1, wall=0.15):
        """A room with its door shut: walls around, the inside unknown (never seen, not free space)."""
        self.rect(x0, y0, x1, y1)
        self.rect(x0 + wall, y0 + wall, x1 - wall, y1 - wall, UNKNOWN)

    def box(self, cx, cy, sx, sy):
        self.rect(cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2)

    def _centres(self):
        rows, cols = self.data.shape
        x = (np.arange(cols) + 0.5) * RESOLUTION
        y = (np.arange(rows) + 0.5) * RESOLUTION
        return x[None, :], y[:, None]

    def disc(self, cx, cy, r):
        """Fill the cells whose centres lie within r of (cx, cy) (round pillars, bins, tables)."""
        x, y = self._centres()
        self.data[(x - cx) ** 2 + (y - cy) ** 2 <= r * r] = OCCUPIED

    def rbox(self, cx, cy, sx, sy, deg):
        """Fill a sx x sy box centred at (cx, cy), rotated by deg (a desk or cabinet set at an angle)."""
        x, y = self._centres()
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
        u = (x - cx) * c + (y - cy) * s
        v = -(x - cx) * s + (y - cy) * c
        self.data[(np.abs(u) <= sx / 2) & (np.abs(v) <= sy / 2)] = OCCUPIED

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
    """The seed's arena 1: a 4 x 4 m room with few obstacles, none of them repeated or symmetric."""
    c = Canvas(4.0, 4.0)
    c.rect(WALL, 3.5, 1.5, 4.0 - WALL)            # low shelf along the north wall, west end
    c.disc(3.2, 3.0, 0.15)                        # round pillar
    c.rbox(3.5, 1.7, 0.5, 0.4, 25.0)              # a box left at an angle by the east wall
    robots = [
        robot("robot_0", 1.0, 1.0, 90, [[1.0, 2.9], [2.4, 3.0], park(1.5, 2.0, 0, 10.0)]),
        robot("robot_1", 2.0, 1.0, 90, [[3.4, 0.7], [2.8, 1.2], [2.8, 2.6], [3.55, 2.6],
                                       park(2.8, 2.0, 180, 10.0)]),
    ]
    desc = ("4 x 4 m room with a low shelf on one wall, a round pillar and a box set at an angle. "
            "robot_0 and robot_1 start side by side, explore, and end parked facing each other 1.3 m "
            "apart.")
    return c, {"max_speed": {"v": 0.3, "w_deg": 90}}, robots, desc


def park_in_view():
    """arena2's classroom for the mutual-detection filter test: park in view, once the filter can.

    Hold waypoints (``hold: true``) order the events by conditions, not by
    timing: robot_0 explores the middle of the room and holds in the aisle
    between the second and third desk columns, facing north; robot_1 holds
    from the start in the centre aisle, out of robot_0's view from there. A
    test client releases robot_1 once robot_0's filter can place it (a
    transform and its pose); robot_1 then parks 3.2 m in front of robot_0,
    north of the centre aisle (a place robot_0 has seen only in passing), for
    30 s and holds; released then, robot_0 drives 1.5 m towards it, looks
    left and right and holds (its SLAM integrates scans of a standing robot
    only every temporalUpdate, of a moving one every linearUpdate /
    angularUpdate). robot_1 drives only 3 m in all, so that its SLAM pose
    barely drifts. Released twice more instead (robot_1 staying where it
    is), robot_0 explores the north of the middle and holds at the end (the
    fault test that kills robot_1).
    """
    c, defaults, _, _ = arena2()
    robots = [
        robot("robot_0", 5.85, 2.4, -90, [
            [5.85, 0.8], [7.85, 0.8], [7.85, 3.9], [5.85, 3.9],
            {"x": 5.85, "y": 2.4, "theta_deg": 90, "hold": True},
            {"x": 5.85, "y": 3.9, "theta_deg": 30}, {"x": 5.85, "y": 3.9, "theta_deg": 150},
            {"x": 5.85, "y": 3.9, "theta_deg": 90, "hold": True},
            [7.85, 3.9], [7.85, 8.1], [5.85, 8.1],
            {"x": 5.85, "y": 5.6, "theta_deg": -90, "hold": True}]),
        robot("robot_1", 3.8, 4.75, 0, [
            {"x": 3.8, "y": 4.75, "theta_deg": 0, "hold": True},
            [5.85, 4.75], {"x": 5.85, "y": 5.6, "theta_deg": -90, "wait": 30.0, "hold": True}]),
    ]
    desc = ("arena2's classroom, two robots, for the mutual-detection filter test (hold waypoints: "
            "run it with a client that publishes /sim/release). robot_0 explores the middle and holds "
            "between two desk columns facing north; robot_1 holds from the start in the centre aisle, "
            "out of robot_0's view from there; released, it parks 3.2 m in front of robot_0 for 30 s "
            "and holds; released, robot_0 drives 1.5 m towards it, looks left and right and holds. "
            "Released twice more instead, robot_0 explores the north of the middle and holds.")
    return c, defaults, robots, desc


def arena2():
    """The seed's arena 2: a 13 x 9 m classroom, front (whiteboard) on the west wall.

    Not symmetric, as real rooms are not: the door (in a recess) is in the
    south wall at the front, the teacher's desk stands at the front north of
    the centre aisle, a chimney breast juts from the north wall, a bookshelf
    runs along the back wall and a counter along the south wall at the back;
    the five desk columns are unevenly spaced and incomplete (a desk missing
    in the third column, a short fourth column, a round group table instead
    of the north half of the last column, whose south half is set askew); the
    building's columns stand on a 4 m grid that is not centred in the room.
    """
    c = Canvas(13.0, 9.0)
    c.rect(1.0, 5.3, 1.7, 6.9)                     # teacher's desk (front, north of the centre aisle)
    c.rect(1.5, WALL, 1.65, 0.45)                  # door recess: jambs either side of the door
    c.rect(2.65, WALL, 2.8, 0.45)
    c.rect(6.0, 8.5, 7.0, 9.0 - WALL)              # chimney breast on the north wall
    c.rect(10.9, 5.4, 11.3, 7.6)                   # reading corner at the back: bookshelves as dividers
    c.rect(10.9, 5.4, 13.0 - WALL, 5.8)            #   (entrance from the north aisle)
    c.disc(12.45, 7.2, 0.25)                       #   a low round table in it
    c.rect(10.6, WALL, 12.4, 0.55)                 # counter with cupboards, south wall at the back
    for x in (4.8, 8.8):                           # structural columns: in both walls and free-standing
        c.rect(x - 0.15, WALL, x + 0.15, 0.4)
        c.rect(x - 0.15, 8.6, x + 0.15, 9.0 - WALL)
        c.disc(x, 4.3, 0.17)
    # Desk columns of double desks (0.6 m deep, 1.0 m wide, pupils facing the front), two desks
    # south and two north of the centre aisle; every desk stands a little off the grid and askew,
    # as desks do (deterministic jitter).
    jit = np.random.default_rng(2013)
    columns = [(2.9, (1.9, 2.9, 5.7, 6.7), 0.0),
               (4.8, (1.9, 2.9, 5.7, 6.7), 0.0),
               (6.9, (1.9, 2.9, 5.7), 0.0),            # a desk missing
               (8.8, (1.9, 5.7, 6.7), 0.0),            # a short column
               (11.0, (1.9, 2.9), 6.0)]                # only a south half, pushed askew
    for cx, ys, skew in columns:
        for cy in ys:
            c.rbox(cx + jit.uniform(-0.05, 0.05), cy + jit.uniform(-0.04, 0.04), 0.6, 1.0,
                   skew + jit.uniform(-5.0, 5.0))
    robots = [
        robot("robot_0", 0.6, 1.0, 90, [
            [0.6, 8.2], [3.8, 8.2], park(3.8, 4.75, 0, 30.0),
            [2.0, 4.75], [2.0, 0.8], [3.8, 0.8], park(3.8, 3.85, 90, 40.0),
        ]),
        robot("robot_1", 5.85, 2.4, -90, [
            [5.85, 0.8], [7.85, 0.8], [7.85, 3.9], [5.85, 3.9], [5.85, 4.75],
            park(5.35, 4.75, 180, 32.0),
            [7.85, 4.75], park(10.0, 4.6, 90, 25.0),
            [7.85, 4.75], [7.85, 8.1], [5.85, 8.1], park(5.85, 5.6, -90, 5.0),
        ]),
        robot("robot_2", 11.75, 6.3, 90, [
            [11.75, 8.2], [10.0, 8.2], [10.0, 4.75], [12.1, 4.75], [12.1, 0.9], [10.0, 0.9], [10.0, 3.0],
            park(10.0, 6.1, -90, 60.0),
        ]),
    ]
    desc = ("13 x 9 m classroom (front on the west wall): door in a recess at the front of the south wall, "
            "teacher's desk, chimney breast, bookshelf and counter, five unevenly spaced and incomplete "
            "desk columns, structural columns on a 4 m grid. robot_0 explores the front, robot_1 the "
            "middle, robot_2 the back, each pair overlapping; robot_1 parks facing robot_0, then meets "
            "robot_2; robot_0 and robot_2 stay more than 6 m apart.")
    return c, {"max_speed": {"v": 0.3, "w_deg": 90}}, robots, desc


def meet3():
    """Rendezvous of three in a 5 x 5 m room whose furniture has no symmetry."""
    c = Canvas(5.0, 5.0)
    c.rbox(1.25, 3.7, 0.9, 0.5, 15.0)             # a desk set at an angle, north-west
    c.rect(4.5, 2.8, 5.0 - WALL, 4.1)              # shelf on the east wall
    c.disc(2.2, 1.1, 0.15)                         # round pillar
    c.rect(3.0, WALL, 3.12, 0.4)                   # door recess in the south wall
    c.rect(3.98, WALL, 4.1, 0.4)
    ctr = (2.5, 2.6)
    parks = []
    for a in (90.0, 210.0, 330.0):
        r = 0.7
        parks.append(park(round(ctr[0] + r * math.cos(math.radians(a)), 3),
                          round(ctr[1] + r * math.sin(math.radians(a)), 3), a - 180.0, 15.0))
    robots = [
        robot("robot_0", 0.6, 0.6, 90, [[0.6, 2.5], [1.3, 2.6], parks[1]]),
        robot("robot_1", 4.4, 0.6, 90, [[4.3, 2.4], [3.7, 2.0], parks[2]]),
        robot("robot_2", 2.5, 4.4, 0, [[4.1, 4.45], [3.2, 3.9], parks[0]]),
    ]
    desc = ("5 x 5 m room with a desk set at an angle, a shelf on one wall, a round pillar and a door "
            "recess; three robots start in three corners and park facing a common point, 1.2 m apart "
            "(rendezvous of three).")
    return c, {"max_speed": {"v": 0.3, "w_deg": 90}}, robots, desc


def far_start():
    """Two rooms joined by a corridor along the north wall, a closed store room between them."""
    c = Canvas(10.0, 5.0)
    c.closed_room(4.0, 0.0, 6.0, 3.9)              # store room between the rooms, door shut
    c.rect(WALL, 2.2, 0.7, 3.6)                    # west room: desk on the west wall,
    c.disc(2.3, 1.7, 0.4)                          #   round table,
    c.rect(3.3, WALL, 4.0, 0.55)                   #   cabinet in the south-east corner
    c.rect(6.9, WALL, 9.1, 0.7)                    # east room: bench along the south wall,
    c.rbox(8.2, 2.5, 0.6, 0.6, 20.0)               #   a crate at an angle,
    c.rect(9.5, 2.9, 10.0 - WALL, 4.3)             #   shelf on the east wall
    robots = [
        robot("robot_0", 0.6, 0.6, 0, [[3.0, 0.9], [3.3, 3.2], [1.1, 4.4], [1.3, 2.9],
                                       park(1.5, 3.0, 21.8, 40.0)]),
        robot("robot_1", 9.3, 1.4, 180, [[6.6, 1.4], [6.6, 3.3], [9.0, 3.3], [9.0, 4.4], [3.4, 4.4],
                                         park(3.0, 3.6, -158.2, 20.0)]),
    ]
    desc = ("10 x 5 m: two differently furnished rooms joined by a 1 m corridor along the north wall, "
            "with a closed store room between them. The robots start 8.7 m apart with no line of "
            "sight, explore their own rooms; robot_1 then comes through the corridor into robot_0's "
            "room and they end parked facing each other (1.6 m).")
    return c, {"max_speed": {"v": 0.3, "w_deg": 90}}, robots, desc


WORLDS = {"arena1": arena1, "arena2": arena2, "meet3": meet3, "far_start": far_start,
          "park_in_view": park_in_view}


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
def check(path, max_time=600.0, scan_every=5):
    """Simulate a world's mission (no noise) and print timing, meetings, map overlap, radio and coverage.

    Map overlap of a pair: the cells (free or wall) both robots' lasers have
    observed, as a fraction of the smaller of the two observed sets, when they
    first see each other and at the end. Radio: the static HELLO delivery
    ratio of ``mrslam.sim.radio`` (default ``RadioParams``) along the mission.
    """
    from mrslam import metrics
    from mrslam.sim import Simulator, load_world, ray_circles
    from mrslam.sim.radio import pair_quality
    world = load_world(path)
    for r in world.robots:
        r.laser.noise_std = 0.0
    sim = Simulator(world, seed=0)
    prefixes = sim.prefixes
    pairs = [(p, q) for i, p in enumerate(prefixes) for q in prefixes[i + 1:]]
    traj = {p: [] for p in prefixes}
    seen_cells = {p: np.zeros(world.grid.data.shape, bool) for p in prefixes}
    nscan = {p: 0 for p in prefixes}
    sees = {}
    mind = {}
    los = {pq: [] for pq in pairs}        # distances at which the pair had line of sight
    pdr = {pq: [] for pq in pairs}        # (t, delivery ratio)
    overlap_at = {}                       # pair -> [(t, overlap)] at every sighting scan
    while not sim.mission_done() and sim.time < max_time:
        for m in sim.step():
            if not hasattr(m, "ranges"):
                continue
            poses = sim.robot_poses()
            lx, ly, lth = sim.laser_pose(m.prefix)
            ang = lth + m.angle_min + m.angle_increment * np.arange(m.ranges.size)
            nscan[m.prefix] += 1
            if nscan[m.prefix] % scan_every == 1:
                f, w = metrics.observed_from_scans(world.grid, [(lx, ly, ang[::2], m.true_ranges[::2],
                                                                 m.range_max)])
                seen_cells[m.prefix] |= f | w
            for q in prefixes:
                if q == m.prefix:
                    continue
                rq = ray_circles(lx, ly, ang, [poses[q][:2]], [world.robot(q).radius])
                hit = np.isfinite(rq) & (m.true_ranges == rq)
                if hit.sum() >= 3:
                    sees.setdefault((m.prefix, q), []).append(m.stamp)
                    pq = tuple(sorted((m.prefix, q), key=prefixes.index))
                    overlap_at.setdefault(pq, []).append(
                        (m.stamp, overlap(seen_cells[pq[0]], seen_cells[pq[1]])))
        if sim._ticks % 50 == 0:
            poses = sim.robot_poses()
            for p in prefixes:
                traj[p].append(poses[p])
            for (p, q) in pairs:
                a, b = poses[p][:2], poses[q][:2]
                d = math.hypot(a[0] - b[0], a[1] - b[1])
                mind[(p, q)] = min(mind.get((p, q), math.inf), d)
                if world.caster.line_of_sight(a[0], a[1], b[0], b[1]):
                    los[(p, q)].append(d)
                if sim._ticks % 100 == 0:
                    pdr[(p, q)].append((sim.time, pair_quality(world.grid, a, b)[0]))
    print("%s: mission %.1f s%s" % (os.path.basename(path), sim.time,
                                    "" if sim.mission_done() else " (NOT finished)"))
    for p in prefixes:
        r = sim.robots[p]
        print("  %s: %s" % (p, ", ".join("wp%d@%.1f%s" % (i, t, "(park %.0fs)" % r.spec.route[i].wait
                                                            if r.spec.route[i].wait else "")
                                      for i, t in r.arrivals)))
    for (p, q), d in sorted(mind.items()):
        print("  %s-%s: min distance %.2f m; line of sight %.0f %% of the time%s" % (
            p, q, d, 100.0 * len(los[(p, q)]) / max(1, len(traj[p])),
            ", min %.2f m with it" % min(los[(p, q)]) if los[(p, q)] else ""))
    for (p, q), ts in sorted(sees.items()):
        print("  %s sees %s: %d scans, %.1f .. %.1f s" % (p, q, len(ts), ts[0], ts[-1]))
    for pq in pairs:
        a, b = seen_cells[pq[0]], seen_cells[pq[1]]
        ov = overlap_at.get(pq)
        if ov:
            # The rendezvous: the longest run of sightings (gaps < 1 s); its start and end.
            runs, k0 = [], 0
            for k in range(1, len(ov) + 1):
                if k == len(ov) or ov[k][0] - ov[k - 1][0] > 1.0:
                    runs.append((ov[k - 1][0] - ov[k0][0], k0, k - 1))
                    k0 = k
            _, i, j = max(runs)
            txt = "first sighting t=%.1f s: %.0f %%; rendezvous t=%.1f .. %.1f s: %.0f .. %.0f %%;" % (
                ov[0][0], 100 * ov[0][1], ov[i][0], ov[j][0], 100 * ov[i][1], 100 * ov[j][1])
        else:
            txt = "(never see each other);"
        print("  %s-%s map overlap (of the smaller map): %s at the end %.0f %% (maps %d / %d cells)" % (
            pq[0], pq[1], txt, 100 * overlap(a, b), a.sum(), b.sum()))
    for pq in pairs:
        v = np.array([x for _, x in pdr[pq]])
        if v.size:
            print("  %s-%s radio delivery ratio: min %.2f, median %.2f, max %.2f, >= 0.8 %.0f %% of the time"
                  % (pq[0], pq[1], v.min(), np.median(v), v.max(), 100.0 * np.mean(v >= 0.8)))
    print("  coverage (free cells within 5 m line of sight of a trajectory): %.1f %%"
          % (100 * coverage(world, traj)))
    return sim


def overlap(a, b):
    """|a & b| / min(|a|, |b|) of two boolean masks (0 if either is empty)."""
    n = min(int(a.sum()), int(b.sum()))
    return float((a & b).sum()) / n if n else 0.0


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
    free = grid.data == FREE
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
