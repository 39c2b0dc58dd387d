"""What the nodes refuse before it can reach a map: map messages (rosconv.grid_from_msg and
contributions_from_msg, the merger's, map_exchange's and map_saver's inputs), and scans whose frame
tf2 refuses (the filter passes them through)."""

from devel_space import run_with_devel  # noqa: E402 (this folder is on sys.path)

CHECK = r'''
import numpy as np
from nav_msgs.msg import OccupancyGrid
from mrslam.mapio import Grid
from mrslam.nodes.rosconv import contributions_from_msg, contributions_to_msg, grid_from_msg
from mrslam.relay import Contribution

def grid_msg(w, h, data):
    m = OccupancyGrid()
    m.info.width, m.info.height, m.info.resolution, m.data = w, h, 0.05, data
    m.info.origin.orientation.w = 1.0
    return m

def refused(msg, what):
    try:
        grid_from_msg(msg)
    except ValueError as e:
        assert what in str(e), (what, str(e))
        return
    raise AssertionError("accepted: %s" % what)

assert grid_from_msg(grid_msg(2, 2, [-1, 0, 50, 100])).data.tolist() == [[-1, 0], [50, 100]]
refused(grid_msg(3, 2, [0] * 4), "data has 4 cells, info says 3x2")
for w, h in ((0, 0), (0, 7), (7, 0)):
    refused(grid_msg(w, h, []), "has no cells (%d x %d)" % (w, h))
refused(grid_msg(2, 2, [0, 127, 0, 0]), "cell values must be -1 (unknown) or 0..100, got 0..127")
refused(grid_msg(2, 2, [0, -100, 0, 0]), "got -100..0")

g = Grid(np.zeros((3, 3), np.int8), 0.05)
ok = contributions_to_msg([Contribution("robot_1", "robot_1", (1.0, 2.0, 0.5), 3.0, g, "", 1.8e9)],
                          "robot_0/Global_map", None)
assert contributions_from_msg(ok)[0].epoch == 1.8e9
bad_map = contributions_to_msg([Contribution("robot_1", "robot_1", (0.0, 0.0, 0.0), 3.0, g, "", 0.0)],
                               "robot_0/Global_map", None)
for w, h, data, what in ((0, 0, [], "no cells"), (3, 3, [0] * 8 + [101], "cell values")):
    m = bad_map.contributions[0].map
    m.info.width, m.info.height, m.data = w, h, data
    try:
        contributions_from_msg(bad_map)
    except ValueError as e:
        assert what in str(e), str(e)
    else:
        raise AssertionError("a contribution with %s accepted" % what)
# a placement without a map (an empty map): a bad entry, except where placements are taken
plc = contributions_to_msg([Contribution("robot_0", "", (1.0, 2.0, 0.5), 3.0, None, "robot_1", 1.8e9)],
                           "robot_1/map", None)
assert plc.contributions[0].map.info.width == 0 and plc.contributions[0].map.header.frame_id == "robot_0/map"
(c,) = contributions_from_msg(plc, placements=True)
assert c.grid is None and c.pose == (1.0, 2.0, 0.5) and c.origin == "robot_1"
try:
    contributions_from_msg(plc)
except ValueError as e:
    assert "no cells" in str(e), str(e)
else:
    raise AssertionError("a placement taken for a map")
m = plc.contributions[0].map
m.info.width, m.info.height = 0, 3                    # not empty: a malformed map, never a placement
try:
    contributions_from_msg(plc, placements=True)
except ValueError as e:
    assert "no cells" in str(e), str(e)
else:
    raise AssertionError("a 0 x 3 map taken for a placement")
for epoch in (1e15, -1.0, float("nan")):
    ok.contributions[0].epoch = epoch
    try:
        contributions_from_msg(ok)
    except ValueError as e:
        assert "epoch" in str(e)
    else:
        raise AssertionError("epoch %r accepted" % epoch)
print("ok")
'''


def test_map_messages_no_map_could_come_from_are_refused():
    p = run_with_devel(CHECK)
    assert p.returncode == 0 and p.stdout.strip().endswith("ok"), p.stdout + p.stderr


FILTER = r'''
import rospy, tf2_ros
rospy.rostime.set_rostime_initialized(True)
from sensor_msgs.msg import LaserScan
from mrslam.nodes import mutual_filter as mf

log, out = [], []
rospy.logwarn_throttle = lambda period, text: log.append(text)

class Pub:
    def publish(self, msg):
        out.append(msg)

n = mf.MutualFilterNode.__new__(mf.MutualFilterNode)
n.enabled, n.poses, n.margin, n.map_frame = True, {"robot_1": None}, 0.1, "robot_0/map"
n.tf_buffer, n.pub, n.filtered_beams = tf2_ros.Buffer(debug=False), Pub(), 0   # (no master)
n._mates_in_map = lambda stamp: [(1.0, 0.0, 0.25)]     # a teammate placed in the own map
from geometry_msgs.msg import TransformStamped
t = TransformStamped()        # tf knows the laser (with an empty buffer tf2 raises LookupException)
t.header.frame_id, t.child_frame_id, t.header.stamp = "robot_0/map", "robot_0/base_laser", rospy.Time(10)
t.transform.rotation.w = 1.0
n.tf_buffer.set_transform(t, "test")
for frame in ("", "/robot_0/base_laser", "robot_0/nowhere"):
    s = LaserScan()
    s.header.frame_id, s.header.stamp = frame, rospy.Time(10)
    s.angle_min, s.angle_increment, s.ranges = -0.1, 0.1, [1.0, 1.0, 1.0]
    n._on_scan(s)
    assert out and out[-1] is s, frame                  # passed through unchanged
    assert log and "no pose of %s in robot_0/map" % frame in log[-1], log
print("ok")
'''


def test_filter_passes_through_scans_whose_frame_tf2_refuses():
    p = run_with_devel(FILTER)
    assert p.returncode == 0 and p.stdout.strip().endswith("ok"), p.stdout + p.stderr
