"""mrslam.sim.bag_export: a mission written to bags with the stamps sim_node uses."""

import json
import os

import numpy as np
import pytest

from mrslam.sim import Simulator, load_world
from mrslam.sim import bag_export

rosbag = pytest.importorskip("rosbag")

WORLDS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "worlds")


def test_bags_have_odometry_tf_at_every_scan_stamp_and_truth(tmp_path):
    world = load_world(os.path.join(WORLDS, "arena1.world.yaml"))
    n = bag_export.export(world, str(tmp_path), seed=4, duration=2.0)
    assert set(n) == {"robot_0", "robot_1"} and all(v == 20 for v in n.values())
    truth = json.load(open(str(tmp_path / "truth.json")))
    ref = Simulator(load_world(os.path.join(WORLDS, "arena1.world.yaml")), seed=4)
    ref_truth = {}
    for _ in range(200):
        for m in ref.step():
            if type(m).__name__ == "LaserScan":
                ref_truth.setdefault(m.prefix, []).append([m.stamp] + list(ref.true_pose(m.prefix)))
    for p in n:
        assert np.allclose(truth["truth"][p], ref_truth[p], atol=1e-12)
        assert truth["start"][p] == pytest.approx(list(world.robot(p).start))
        tf_stamps, scans, odoms, static = set(), [], 0, 0
        with rosbag.Bag(str(tmp_path / (p + ".bag"))) as b:
            for topic, msg, t in b.read_messages():
                if topic == "/tf":
                    (tr,) = msg.transforms
                    assert (tr.header.frame_id, tr.child_frame_id) == (p + "/odom", p + "/base_link")
                    assert t == tr.header.stamp
                    tf_stamps.add(tr.header.stamp)
                elif topic == "/tf_static":
                    static += 1
                    assert msg.transforms[0].child_frame_id == p + "/base_laser_link"
                elif topic == "/%s/base_scan" % p:
                    # written after the odometry tf of its own instant
                    assert msg.header.stamp in tf_stamps
                    assert msg.header.frame_id == p + "/base_laser_link" and len(msg.ranges) == 683
                    scans.append(msg.header.stamp.to_sec())
                elif topic == "/%s/odom" % p:
                    odoms += 1
        assert static == 1 and odoms == 100 and len(scans) == 20
        assert scans == pytest.approx([r[0] for r in ref_truth[p]])


def test_unknown_robot_is_a_clear_error(tmp_path):
    world = load_world(os.path.join(WORLDS, "arena1.world.yaml"))
    with pytest.raises(ValueError, match="no robot robot_7"):
        bag_export.export(world, str(tmp_path / "x"), prefixes=["robot_7"])
    assert not (tmp_path / "x").exists()
