"""make demo: a simulated team mission, headless, faster than real time.

Starts ``team_sim.launch`` on its own ROS master, records every robot's
partial and global map, ground-truth trajectory, accepted alignments and
exchange statistics until the simulator reports the routes done (plus --settle sim s,
and on until every robot has merged every teammate, at most --settle-max), then writes
to the output directory:

* ``<robot>_map.{pgm,yaml,png}`` and ``<robot>_global_map.{pgm,yaml,png}``;
* ``team.png``: the ground-truth world, each robot's global map (placed in
  the world by the robot's start pose) and the true trajectories;
* ``slam_poses.json``: those SLAM pose samples with their ground truth;
* ``metrics.json``: per robot coverage, occupied precision/recall within one
  cell, free-space IoU, teammate footprints; the SLAM pose error (tf
  ``P/map -> P/base_link`` against the ground truth relative to the start,
  sampled once per sim second); per teammate placement (own alignment, or
  ``via`` the teammate that relayed it),
  its error against the simulator's ground truth; exchanges and bytes sent;
  wall and simulated time;

and prints a summary table. ``.venv/bin/python tools/demo.py --help`` for options (after
``source .ws/devel/setup.bash``).
"""

import argparse
import json
import math
import os
import subprocess
import sys
import threading
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "src"))
sys.path.insert(0, os.path.join(ROOT, "tools"))

from mrslam import geometry, mapio, metrics  # noqa: E402
from mrslam.sim import load_world  # noqa: E402
from private_master import free_port, start_master, stop  # noqa: E402


def resolve_world(name):
    if os.path.isfile(name):
        return os.path.abspath(name)
    path = os.path.join(ROOT, "worlds", name + ".world.yaml")
    if not os.path.isfile(path):
        sys.exit("demo: no world %r (looked for %s)" % (name, path))
    return path


class Recorder:
    """Subscribes to what the demo reports; thread-safe snapshots."""

    def __init__(self, prefixes, scan_every=5):
        import rospy
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import Bool, String
        from mrslam.nodes.rosconv import OccupancyGridNp, quaternion_to_yaw
        self.rospy = rospy
        self._yaw = quaternion_to_yaw
        self.lock = threading.Lock()
        self.maps, self.globals, self.align, self.stats = {}, {}, {}, {}
        self.paths = {p: [] for p in prefixes}
        self.scans = {p: [] for p in prefixes}
        self.scan_every = scan_every
        self._scan_n = {p: 0 for p in prefixes}
        self.filtered_n = {p: 0 for p in prefixes}   # scans the SLAM node was offered
        self.done = False
        self.sim_time = 0.0
        # SLAM pose vs ground truth, once per sim second: the tf lookup is made later, from
        # a buffer long enough that the map -> odom correction of that stamp has arrived
        import tf2_ros
        self.tf = tf2_ros.Buffer(cache_time=rospy.Duration(120.0))
        self._tf_listener = tf2_ros.TransformListener(self.tf)
        self.pose_err = {p: [] for p in prefixes}
        self._pending = {p: [] for p in prefixes}
        for p in prefixes:
            rospy.Subscriber("/%s/map" % p, OccupancyGridNp, self._store, (self.maps, p), queue_size=1)
            rospy.Subscriber("/%s/global_map" % p, OccupancyGridNp, self._store, (self.globals, p),
                             queue_size=1)
            rospy.Subscriber("/%s/merger/alignments" % p, String, self._json, (self.align, p))
            rospy.Subscriber("/%s/map_exchange/stats" % p, String, self._json, (self.stats, p))
            rospy.Subscriber("/%s/base_pose_ground_truth" % p, Odometry, self._truth, p, queue_size=50)
            rospy.Subscriber("/%s/base_scan" % p, LaserScan, self._scan, p, queue_size=50)
            rospy.Subscriber("/%s/scan_filtered" % p, LaserScan, self._count_filtered, p, queue_size=50)
        rospy.Subscriber("/sim/mission_done", Bool, self._done)

    def _store(self, msg, args):
        store, p = args
        with self.lock:
            store[p] = msg

    def _json(self, msg, args):
        store, p = args
        with self.lock:
            store[p] = json.loads(msg.data)

    def _truth(self, msg, p):
        t = msg.header.stamp.to_sec()
        pose = (t, msg.pose.pose.position.x, msg.pose.pose.position.y, self._yaw(msg.pose.pose.orientation))
        with self.lock:
            if not self.paths[p] or int(t) != int(self.paths[p][-1][0]):
                self._pending[p].append((msg.header.stamp, pose))
            self.paths[p].append(pose)
            self.sim_time = max(self.sim_time, t)

    def slam_poses(self, delay=5.0):
        """Look up the SLAM pose of the truth samples at least ``delay`` sim s old."""
        with self.lock:
            todo = {p: [x for x in v if x[1][0] <= self.sim_time - delay] for p, v in self._pending.items()}
            for p, v in todo.items():
                self._pending[p] = self._pending[p][len(v):]
        for p, v in todo.items():
            for stamp, truth in v:
                try:
                    tr = self.tf.lookup_transform("%s/map" % p, "%s/base_link" % p, stamp, self.rospy.Duration(0))
                except Exception:   # no SLAM pose yet (before the first update) or dropped from the cache
                    continue
                est = (tr.transform.translation.x, tr.transform.translation.y, self._yaw(tr.transform.rotation))
                with self.lock:
                    self.pose_err[p].append((truth, est))

    def _scan(self, msg, p):
        self._scan_n[p] += 1
        if self._scan_n[p] % self.scan_every:
            return
        with self.lock:
            self.scans[p].append(msg)

    def all_merged(self, prefixes):
        """True when every robot has an accepted transform for every teammate."""
        with self.lock:
            return all((self.align.get(p) or {}).get(q, {}).get("accepted") is not None
                       for p in prefixes for q in prefixes if q != p)

    def _count_filtered(self, msg, p):
        self.filtered_n[p] += 1

    def _done(self, msg):
        self.done = bool(msg.data)

    def snapshot(self):
        """A copy of what was recorded (call with the lock held)."""
        snap = Recorder.__new__(Recorder)
        snap.maps, snap.globals = dict(self.maps), dict(self.globals)
        snap.align, snap.stats = dict(self.align), dict(self.stats)
        snap.paths = {p: list(v) for p, v in self.paths.items()}
        snap.scans = {p: list(v) for p, v in self.scans.items()}
        snap.sim_time, snap.done = self.sim_time, self.done
        snap.pose_err = {p: list(v) for p, v in self.pose_err.items()}
        snap.scan_counts = {p: (self._scan_n[p], self.filtered_n[p]) for p in self._scan_n}
        return snap


def _warm_up_matplotlib():
    """Import matplotlib (and build its font cache on a new machine) while the mission runs."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401


def grid_of(msg):
    from mrslam.nodes.rosconv import grid_from_msg
    return grid_from_msg(msg)


def observed_space(world, rec, worldspec):
    """Free and wall cells the team's lasers covered (from recorded scans and true poses)."""
    items = []
    for p, scans in rec.scans.items():
        path = np.array(rec.paths[p])
        if len(path) == 0:
            continue
        lx, ly, lth = worldspec.robot(p).laser.pose
        for s in scans:
            t = s.header.stamp.to_sec()
            i = int(np.argmin(np.abs(path[:, 0] - t)))
            _, x, y, th = path[i]
            ang = th + lth + s.angle_min + s.angle_increment * np.arange(len(s.ranges))
            r = np.array(s.ranges, float)   # REP 117 readings: observed_from_scans sorts them
            items.append((x + math.cos(th) * lx - math.sin(th) * ly,
                          y + math.sin(th) * lx + math.cos(th) * ly, ang, r, s.range_max))
    return metrics.observed_from_scans(world, items)


def figure(path, world, worldspec, grids, rec):
    """team.png: the ground truth and each robot's global map (placed in the world by the robot's
    true start pose), shown as their saved PGMs (occupied / free / unknown), with the true
    trajectories."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch
    n = len(grids) + 1
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 4.2), squeeze=False)
    ext = (world.origin[0], world.origin[0] + world.width * world.resolution,
           world.origin[1], world.origin[1] + world.height * world.resolution)
    colours = ["tab:red", "tab:blue", "tab:green", "tab:orange"]

    def show(ax, g, title):
        ax.imshow(mapio.to_trinary_array(g), cmap="gray", vmin=0, vmax=255, extent=ext,
                  interpolation="nearest")
        for k, (p, pts) in enumerate(rec.paths.items()):
            if pts:
                a = np.array(pts)
                ax.plot(a[:, 1], a[:, 2], "-", color=colours[k % 4], lw=1, label="%s (true path)" % p)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal")
    show(axes[0][0], world, "ground truth (world frame)")
    for k, (p, g) in enumerate(sorted(grids.items())):
        gw = metrics.resample_to(g, worldspec.robot(p).start, world)
        show(axes[0][k + 1], gw, "%s global map, placed by its true start" % p)
    handles, _ = axes[0][0].get_legend_handles_labels()
    handles += [Patch(facecolor=c, edgecolor="0.5", label=l) for c, l in
                (("black", "occupied"), ("white", "free"), ("#cdcdcd", "unknown"))]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--world", default="arena2", help="world name in worlds/ or a .world.yaml path")
    ap.add_argument("--robots", type=int, default=0, help="number of robots (default: all in the world)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out"))
    ap.add_argument("--rtf", type=float, default=2.0, help="real-time factor of the simulation")
    ap.add_argument("--settle", type=float, default=40.0,
                    help="sim seconds to keep running after the routes are done (last exchanges)")
    ap.add_argument("--settle-max", type=float, default=120.0,
                    help="after --settle, keep running (robots parked, exchanging) until every robot has "
                         "accepted a transform for every teammate, at most this many sim seconds after "
                         "the routes are done")
    ap.add_argument("--timeout", type=float, default=1800.0, help="wall-clock limit [s]")
    ap.add_argument("--no-filter", action="store_true", help="disable the mutual-detection filter")
    args = ap.parse_args(argv)

    world_file = resolve_world(args.world)
    worldspec = load_world(world_file)
    prefixes = worldspec.prefixes[:args.robots] if args.robots else worldspec.prefixes
    os.makedirs(args.out, exist_ok=True)
    log = open(os.path.join(args.out, "ros.log"), "w")
    print("demo: %s, %d robots (%s), %.1fx real time; log in %s"
          % (os.path.basename(world_file), len(prefixes), ", ".join(prefixes), args.rtf,
             os.path.join(args.out, "ros.log")), flush=True)
    team = None
    t_wall0 = time.monotonic()
    launch, env = start_master(log, "demo")
    cmd = ["roslaunch", "--wait", "mrslam", "team_sim.launch",
           "world:=%s" % world_file, "robots:=%d" % len(prefixes),
           "real_time_factor:=%g" % args.rtf, "olsrd_port:=%d" % free_port(),
           "filter:=%s" % ("false" if args.no_filter else "true")]
    try:
        team = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env,
                                start_new_session=True)
        import rospy
        rospy.init_node("demo_recorder", disable_signals=True)
        threading.Thread(target=_warm_up_matplotlib, daemon=True).start()
        rec = Recorder(prefixes)
        done_at = merged_at = None
        last = 0.0
        while True:
            time.sleep(0.5)
            if team.poll() is not None:
                sys.exit("demo: the team launch exited early (code %s); see %s"
                         % (team.returncode, os.path.join(args.out, "ros.log")))
            if time.monotonic() - t_wall0 > args.timeout:
                print("demo: wall-clock limit reached, writing what there is", flush=True)
                break
            if rec.done and done_at is None:
                done_at = rec.sim_time
            if done_at is not None and rec.sim_time >= done_at + args.settle:
                if merged_at is None and rec.all_merged(prefixes):
                    merged_at = rec.sim_time      # then a few merge periods for the global maps
                if (rec.sim_time >= done_at + max(args.settle, args.settle_max)
                        or (merged_at is not None and rec.sim_time >= merged_at + 6.0)):
                    break
            rec.slam_poses()
            if time.monotonic() - last > 15:
                last = time.monotonic()
                print("demo: sim time %.0f s, wall %.0f s%s" % (rec.sim_time, last - t_wall0,
                      ", routes done, settling" if done_at is not None else ""), flush=True)
        wall = time.monotonic() - t_wall0
        rec.slam_poses(delay=0.5)
        with rec.lock:
            snap = rec.snapshot()
        stop(team, launch)        # free the CPU for the report
        report(args, worldspec, prefixes, snap, wall)
    finally:
        stop(team, launch)


def report(args, worldspec, prefixes, rec, wall):
    world = worldspec.grid
    obs_free, obs_wall = observed_space(world, rec, worldspec)
    out = {"world": os.path.basename(worldspec.path) if hasattr(worldspec, "path") else args.world,
           "robots": {}, "wall_time_s": round(wall, 1), "sim_time_s": round(rec.sim_time, 1),
           "real_time_factor_achieved": round(rec.sim_time / max(wall, 1e-6), 2),
           "observed_free_cells": int(obs_free.sum()), "observed_wall_cells": int(obs_wall.sum()),
           "world_resolution": world.resolution}
    globals_ = {}
    for p in prefixes:
        start = worldspec.robot(p).start
        mates = [(worldspec.robot(q).radius, [(x, y) for _, x, y, _ in rec.paths[q][::10]])
                 for q in prefixes if q != p]
        r = {}
        for kind, store in (("map", rec.maps), ("global_map", rec.globals)):
            if p not in store:
                r[kind] = None
                continue
            g = grid_of(store[p])
            base = os.path.join(args.out, "%s_%s" % (p, kind))
            mapio.save_map(g, base + ".yaml")
            save_png(g, base + ".png")
            r[kind] = metrics.map_scores(world, g, start, obs_free, obs_wall, tol=1,
                                         teammate_paths=mates)
            r[kind]["size"] = [g.width, g.height]
            if kind == "global_map":
                globals_[p] = g
        trans = {}
        for q, a in (rec.align.get(p) or {}).items():
            if a.get("accepted") is None:
                trans[q] = {"accepted": None, "last_reason": a.get("last_reason", "")}
                continue
            truth = geometry.between(start, worldspec.robot(q).start)
            et, er = metrics.transform_error(tuple(a["accepted"]), truth)
            trans[q] = {"accepted": list(a["accepted"]), "truth": list(truth), "error_m": round(et, 4),
                        "error_deg": round(er, 3), "via": a.get("via")}
        r["transforms"] = trans
        r["slam_pose_error"] = slam_pose_error(start, rec.pose_err.get(p) or [])
        raw_n, filt_n = rec.scan_counts.get(p, (0, 0))
        r["scans"] = {"raw": raw_n, "filtered": filt_n}   # base_scan and scan_filtered seen by the recorder
        st = rec.stats.get(p) or {}
        r["exchanges"] = st.get("exchanges", 0)
        r["bytes_sent"] = st.get("bytes_sent", 0)
        r["raw_full_map_bytes"] = st.get("raw_full_bytes", 0)
        r["teammate_footprint"] = bool(r["global_map"] and r["global_map"]["footprint_cells"] > 0)
        out["robots"][p] = r
    with open(os.path.join(args.out, "metrics.json"), "w") as f:
        json.dump(out, f, indent=2)
    # the samples behind slam_pose_error: truth (t, x, y, theta in the world) and the SLAM
    # pose (x, y, theta in the robot's map frame) at the same stamp
    with open(os.path.join(args.out, "slam_poses.json"), "w") as f:
        json.dump({p: {"start": list(worldspec.robot(p).start),
                       "samples": [[list(tr), list(est)] for tr, est in rec.pose_err.get(p) or []]}
                   for p in prefixes}, f)
    if globals_:
        figure(os.path.join(args.out, "team.png"), world, worldspec, globals_, rec)
    print_summary(out, args.out)


def slam_pose_error(start, pairs):
    """SLAM pose (in the robot's map frame) against the truth relative to ``start``."""
    if not pairs:
        return None
    et, eh = [], []
    for (_, x, y, th), est in pairs:
        t, r = metrics.transform_error(est, geometry.between(start, (x, y, th)))
        et.append(t)
        eh.append(r)
    return {"samples": len(pairs), "mean_m": round(float(np.mean(et)), 4), "max_m": round(float(np.max(et)), 4),
            "final_m": round(et[-1], 4), "mean_deg": round(float(np.mean(eh)), 3),
            "max_deg": round(float(np.max(eh)), 3), "final_deg": round(eh[-1], 3)}


def save_png(g, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.image
    # the same picture as the trinary PGM beside it (occupied 0, free 254, unknown 205)
    matplotlib.image.imsave(path, mapio.to_trinary_array(g), cmap="gray", vmin=0, vmax=255)


def print_summary(out, outdir):
    print("\nmrslam demo: %s, sim %.0f s in %.0f s wall (%.1fx)" % (
        out["world"], out["sim_time_s"], out["wall_time_s"], out["real_time_factor_achieved"]))
    print("%-8s %-10s %8s %8s %8s %8s %5s %9s  %s" % ("robot", "map", "coverage", "occ_prec", "occ_rec",
                                                       "free_iou", "feet", "exch/KB", "transforms (err m/deg)"))
    for p, r in out["robots"].items():
        for kind in ("map", "global_map"):
            s = r.get(kind)
            tr = ""
            if kind == "global_map":
                tr = ", ".join("%s %s%s" % (q, "%.3f/%.2f" % (t["error_m"], t["error_deg"])
                                           if t.get("accepted") else "none",
                                           " (via %s)" % t["via"] if t.get("via") else "")
                               for q, t in r["transforms"].items()) or "none"
            if s is None:
                print("%-8s %-10s %s" % (p, kind, "(none received)"))
                continue
            exch = "%4d/%-4.0f" % (r["exchanges"], r["bytes_sent"] / 1024.0) if kind == "map" else ""
            print("%-8s %-10s %8.3f %8.3f %8.3f %8.3f %5d %9s  %s" % (
                p, kind, s["coverage"], s["occ_precision"], s["occ_recall"], s["free_iou"],
                s["footprint_cells"], exch, tr))
    for p, r in out["robots"].items():
        e = r.get("slam_pose_error")
        print("%-8s SLAM pose vs truth: %s; scans raw/filtered %d/%d" % (p, "no samples" if not e else
              "mean %.3f m / %.2f deg, max %.3f m / %.2f deg, final %.3f m / %.2f deg (%d samples)"
              % (e["mean_m"], e["mean_deg"], e["max_m"], e["max_deg"], e["final_m"], e["final_deg"], e["samples"]),
              r["scans"]["raw"], r["scans"]["filtered"]))
    print("feet: occupied cells (of the world's %g m grid) on teammates' true paths away from walls; "
          "exch/KB: exchanges and KB this robot sent" % out.get("world_resolution", 0.0))
    print("written to %s (metrics.json, slam_poses.json, team.png, ros.log, "
          "<robot>_map/_global_map .pgm/.yaml/.png)" % outdir)


if __name__ == "__main__":
    main()
