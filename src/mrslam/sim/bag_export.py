"""A simulated mission written to ROS bags without a ROS graph: deterministic, load-independent.

``python -m mrslam.sim.bag_export WORLD OUT_DIR [--seed N] [--robots robot_0,robot_1]
[--duration S]`` runs :class:`mrslam.sim.Simulator` on a world until every
route is done (or ``--duration`` sim seconds) and writes, per robot ``P``,
``OUT_DIR/P.bag`` with ``/P/base_scan`` (sensor_msgs/LaserScan), ``/P/odom``
(nav_msgs/Odometry), ``/tf`` (``P/odom -> P/base_link``) and ``/tf_static``
(``P/base_link -> P/base_laser_link``), all stamped with the sim time of the
step that produced them, exactly what sim_node publishes. ``OUT_DIR/truth.json``
holds each robot's start pose and its ground truth (t, x, y, theta) at every
scan's stamp. ``slam_offline OUT_DIR/P.bag --out DIR`` then maps one robot from
the same data every time (it processes every scan; a live slam_node under CPU
load may drop some), which separates SLAM effects from timing effects.

Needs the ``rosbag`` Python package (ROS), imported on use only.
"""

import argparse
import json
import os
import sys

from mrslam.sim.simulator import LaserScan, Simulator
from mrslam.sim.world import WorldError, load_world


def export(world, out_dir, seed=0, prefixes=None, duration=0.0, max_time=3600.0):
    """Run ``world`` (a World) and write the bags and truth.json into ``out_dir``.

    Returns {prefix: number of scans written}.
    """
    import rosbag
    import rospy
    from tf2_msgs.msg import TFMessage

    from mrslam.nodes.rosconv import odometry_msg, sim_scan_msg, transform_msg

    sim = Simulator(world, seed=seed)
    chosen = [p for p in sim.prefixes if not prefixes or p in prefixes]
    unknown = sorted(set(prefixes or ()) - set(sim.prefixes))
    if unknown:
        raise ValueError("no robot %s in the world (have %s)" % (", ".join(unknown), ", ".join(sim.prefixes)))
    os.makedirs(out_dir, exist_ok=True)
    bags = {p: rosbag.Bag(os.path.join(out_dir, p + ".bag"), "w") for p in chosen}
    truth = {p: [] for p in chosen}
    try:
        for p, b in bags.items():
            t = transform_msg(p + "/base_link", p + "/base_laser_link", *world.robot(p).laser.pose,
                              rospy.Time.from_sec(sim.time))
            b.write("/tf_static", TFMessage(transforms=[t]), rospy.Time.from_sec(max(sim.time, 1e-3)))
        while sim.time < max_time:
            if duration > 0 and sim.time >= duration - 1e-9:
                break
            if duration <= 0 and sim.mission_done():
                break
            samples = [m for m in sim.step() if m.prefix in bags]
            # odometry (and tf) before the scans of the same instant, as sim_node publishes them
            samples.sort(key=lambda m: isinstance(m, LaserScan))
            for m in samples:
                st = rospy.Time.from_sec(m.stamp)
                b = bags[m.prefix]
                if isinstance(m, LaserScan):
                    b.write("/%s/base_scan" % m.prefix, sim_scan_msg(m, st), st)
                    truth[m.prefix].append((m.stamp,) + tuple(sim.true_pose(m.prefix)))
                else:
                    b.write("/tf", TFMessage(transforms=[transform_msg(m.frame_id, m.child_frame_id, m.x, m.y,
                                                                       m.theta, st)]), st)
                    b.write("/%s/odom" % m.prefix,
                            odometry_msg(m.frame_id, m.child_frame_id, m.x, m.y, m.theta, m.v, m.w, st), st)
    finally:
        for b in bags.values():
            b.close()
    with open(os.path.join(out_dir, "truth.json"), "w") as f:
        json.dump({"world": world.path if hasattr(world, "path") else None, "seed": seed,
                   "end_time": sim.time, "start": {p: list(sim.odom_origin(p)) for p in chosen},
                   "truth": truth}, f)
    return {p: len(v) for p, v in truth.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("world", help="a .world.yaml file")
    ap.add_argument("out_dir")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--robots", default="", help="comma-separated prefixes (default: all)")
    ap.add_argument("--duration", type=float, default=0.0, help="sim seconds (default: until the routes are done)")
    a = ap.parse_args(argv)
    try:
        world = load_world(a.world)
        n = export(world, a.out_dir, a.seed, [p for p in a.robots.split(",") if p], a.duration)
    except (WorldError, ValueError, OSError) as e:
        print("bag_export: %s" % e, file=sys.stderr)
        return 1
    print("bag_export: %s" % ", ".join("%s %d scans" % kv for kv in n.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
