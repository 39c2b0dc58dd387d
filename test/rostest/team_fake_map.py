#!/usr/bin/env python3
"""Stand-in for a robot's SLAM node in the team-layer tests: a synthetic, evolving map.

Publishes a latched ``map`` (nav_msgs/OccupancyGrid, frame ``<prefix>/map``) in
its namespace every ``~period`` seconds (sim time): a seeded random map in
which a patch of cells changes at every update and that sometimes grows by
whole cells (as gmapping's maps do), and a static tf ``<prefix>/map ->
<prefix>/odom`` (identity) so that the robot's pose in its map exists. Like
mrslam's SLAM node, it keeps ``info.map_load_time`` at the time its map began
(a restarted stand-in begins a new map).
With ``~base_tf`` true it also publishes a static ``<prefix>/odom ->
<prefix>/base_link`` (for runs without the simulator, so that poses exist).
With ``~relay_after`` > 0 it also publishes, from that sim time on, a latched
``contributions`` (mrslam/MapContributions) standing in for the merger's: the
robots of ``~relay`` (``[[robot, via], ...]``), each with a synthetic partial
map of its own that evolves like the own map and a placement that moves a
little at every update; map_exchange must relay them (all but the receiver's
own and those placed through the receiver), and tell each robot placed without a
relay (via "") where, in a placement packet. As the merger's, the placements name
this robot as their origin and carry the placed robot's epoch, as the merger knows
it: that of its own map on ``<robot>/maps`` (0 before one arrived).
Parameters: ``~prefix``, ``~period`` [s], ``~seed``, ``~size`` [cells], ``~base_tf``,
``~relay_after`` [s], ``~relay``.
"""
import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import TransformStamped

from mrslam.mapio import Grid
from mrslam.nodes.rosconv import contributions_to_msg, grid_to_msg, MapContributionsNp, OccupancyGridNp
from mrslam.relay import Contribution


def _evolve(grid, rng, k):
    """The next version of a synthetic map: a patch changes; every 7th grows west and north."""
    d = grid.data.copy()
    origin = grid.origin
    if k % 7 == 6:
        d = np.pad(d, ((0, 3), (2, 0)), constant_values=-1)
        origin = (origin[0] - 2 * grid.resolution, origin[1], 0.0)
    h, w = d.shape
    r, c = int(rng.integers(0, h - 6)), int(rng.integers(0, w - 6))
    d[r:r + 6, c:c + 6] = rng.choice(np.array([-1, 0, 100, 65], np.int8), size=(6, 6))
    return Grid(d, grid.resolution, origin)


def main():
    rospy.init_node("fake_map")
    prefix = rospy.get_param("~prefix")
    period = float(rospy.get_param("~period", 2.0))
    rng = np.random.default_rng(int(rospy.get_param("~seed", 0)))
    n = int(rospy.get_param("~size", 120))
    data = np.full((n, n + 20), -1, np.int8)
    data[10:n - 10, 10:n + 10] = 0
    data[rng.random(data.shape) < 0.05] = 100
    grid = Grid(data, 0.05, (-3.0, -3.0, 0.0))
    pub = rospy.Publisher("map", OccupancyGridNp, queue_size=1, latch=True)
    relay_after = float(rospy.get_param("~relay_after", 0.0))
    relay = [tuple(rv) for rv in rospy.get_param("~relay", [])] if relay_after > 0 else []
    cpub = rospy.Publisher("contributions", MapContributionsNp, queue_size=1, latch=True) \
        if relay else None
    others = {}
    epochs = {}       # robot -> epoch of its own map as received (robot/maps' first entry)

    def on_maps(msg, robot):
        for c in msg.contributions[:1]:
            if c.robot == robot:
                epochs[robot] = c.epoch
    _subs = [rospy.Subscriber("%s/maps" % robot, MapContributionsNp, on_maps, robot, queue_size=1)
            for robot, _ in relay]
    for i, (robot, _) in enumerate(relay):
        od = np.full((n - 20, n), -1, np.int8)
        od[5:-5, 5:-5] = 0
        od[rng.random(od.shape) < 0.05] = 100
        others[robot] = Grid(od, 0.05, (-2.0 + i, -1.0, 0.0))
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = prefix + "/map", prefix + "/odom"
    t.transform.rotation.w = 1.0
    static = tf2_ros.StaticTransformBroadcaster()
    tfs = [t]
    if rospy.get_param("~base_tf", False):
        b = TransformStamped()
        b.header.frame_id, b.child_frame_id = prefix + "/odom", prefix + "/base_link"
        b.transform.translation.x = 1.0
        b.transform.rotation.w = 1.0
        tfs.append(b)
    static.sendTransform(tfs)
    k = 0
    began = None      # like mrslam's SLAM node: map_load_time is when this map began, kept
    while not rospy.is_shutdown():
        grid = _evolve(grid, rng, k)
        now = rospy.Time.now()
        if began is None and not now.is_zero():
            began = now
        pub.publish(grid_to_msg(grid, prefix + "/map", now, made=began or now))
        if cpub is not None and rospy.get_time() >= relay_after:
            now = rospy.get_time()
            contribs = []
            for i, (robot, via) in enumerate(relay):
                others[robot] = _evolve(others[robot], rng, k)
                pose = (1.0 + i + 0.01 * k, -2.0 * i, 0.1 * (i + 1) + 0.001 * k)
                contribs.append(Contribution(robot, via, pose, now - 1.0, others[robot], prefix,
                                             epochs.get(robot, 0.0)))
            cpub.publish(contributions_to_msg(contribs, prefix + "/map", rospy.Time.now()))
        k += 1
        try:
            rospy.sleep(period)
        except rospy.ROSInterruptException:
            break


if __name__ == "__main__":
    main()
