"""Message <-> core conversions, in one place (cartographer_ros msg_conversion style)."""

import math

import numpy as np
from geometry_msgs.msg import Quaternion, TransformStamped
import rospy
from nav_msgs.msg import OccupancyGrid, Odometry
from rospy.numpy_msg import numpy_msg
from sensor_msgs.msg import LaserScan

from mrslam.mapio import Grid, check_cell_values
from mrslam.msg import MapContribution, MapContributions
from mrslam.relay import Contribution, MapStart

# OccupancyGrid whose data field is a numpy array: (de)serialises big grids
# without building Python lists. Same wire type and md5 as nav_msgs/OccupancyGrid.
OccupancyGridNp = numpy_msg(OccupancyGrid)
LaserScanNp = numpy_msg(LaserScan)


def robots_file_param(node):
    """The ~robots_file parameter (the robot table's YAML); exits with a one-line fatal log
    when it is not set."""
    import rospy
    path = rospy.get_param("~robots_file", "")
    if not path:
        rospy.logfatal("%s: no ~robots_file parameter: set it to the robot table YAML (e.g. "
                       "_robots_file:=$(rospack find mrslam)/config/robots.yaml; the launch files set it)",
                       node)
        raise SystemExit(1)
    return str(path)


def robot_table_from_params(node):
    """(entries, self entry) from ~robots_file and ~self_prefix / ~self_ip; exits on bad input."""
    import rospy
    from mrslam import team
    robots_file = robots_file_param(node)
    try:
        entries = team.load_robot_table(robots_file)
        return entries, team.find_self(entries, rospy.get_param("~self_prefix", ""),
                                       rospy.get_param("~self_ip", ""))
    except (KeyError, team.RobotTableError) as e:
        rospy.logfatal("%s: %s (set ~robots_file and ~self_prefix or ~self_ip)", node, e)
        raise SystemExit(1)


def olsrd_plugin_port_from_params(node):
    """(plugin, port) from ~olsrd_plugin (default txtinfo) and ~olsrd_port (unset or empty: the
    plugin's port, :func:`mrslam.olsr.client.info_port`); exits on bad values."""
    import rospy
    from mrslam.olsr.client import info_port
    plugin = rospy.get_param("~olsrd_plugin", "txtinfo")
    try:
        return plugin, info_port(plugin, rospy.get_param("~olsrd_port", ""))
    except ValueError as e:
        rospy.logfatal("%s: ~olsrd_plugin / ~olsrd_port: %s", node, e)
        raise SystemExit(1)


def yaw_to_quaternion(yaw):
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def transform_msg(parent, child, x, y, yaw, stamp):
    """A planar geometry_msgs/TransformStamped parent -> child."""
    t = TransformStamped()
    t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, parent, child
    t.transform.translation.x, t.transform.translation.y = x, y
    t.transform.rotation = yaw_to_quaternion(yaw)
    return t


def odometry_msg(frame, child, x, y, yaw, v, w, stamp):
    """A planar nav_msgs/Odometry: pose (x, y, yaw) in frame, twist (v, w) of child."""
    o = Odometry()
    o.header.stamp, o.header.frame_id, o.child_frame_id = stamp, frame, child
    o.pose.pose.position.x, o.pose.pose.position.y = x, y
    o.pose.pose.orientation = yaw_to_quaternion(yaw)
    o.twist.twist.linear.x, o.twist.twist.angular.z = v, w
    return o


def sim_scan_msg(s, stamp):
    """A :class:`mrslam.sim.LaserScan` sample as a (numpy) sensor_msgs/LaserScan."""
    msg = LaserScanNp()
    msg.header.stamp, msg.header.frame_id = stamp, s.frame_id
    msg.angle_min, msg.angle_max, msg.angle_increment = s.angle_min, s.angle_max, s.angle_increment
    msg.time_increment, msg.scan_time = s.time_increment, s.scan_time
    msg.range_min, msg.range_max = s.range_min, s.range_max
    msg.ranges = np.asarray(s.ranges, dtype=np.float32)
    msg.intensities = np.zeros(0, dtype=np.float32)
    return msg


def quaternion_to_yaw(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def grid_from_msg(msg):
    """nav_msgs/OccupancyGrid -> mrslam.mapio.Grid.

    Raises ValueError for a map that is inconsistent (data size against width x height), has no
    cells, holds cell values other than -1 (unknown) and 0..100, or a bad resolution or origin.
    """
    info = msg.info
    n = info.width * info.height
    if len(msg.data) != n:
        raise ValueError("OccupancyGrid data has %d cells, info says %dx%d"
                         % (len(msg.data), info.width, info.height))
    if n == 0:
        raise ValueError("OccupancyGrid has no cells (%d x %d)" % (info.width, info.height))
    data = np.asarray(msg.data, dtype=np.int8).reshape(info.height, info.width).copy()
    check_cell_values(data, "OccupancyGrid")
    o = info.origin
    return Grid(data, info.resolution, (o.position.x, o.position.y, quaternion_to_yaw(o.orientation)),
                frame_id=msg.header.frame_id)


def grid_to_msg(grid, frame_id, stamp, made=None, msg=None):
    """mrslam.mapio.Grid -> nav_msgs/OccupancyGrid (into `msg` if given).

    ``info.map_load_time`` is `made` (when the map's owner made it: relayed copies of a map keep
    it, so the newest copy can be told) or, by default, `stamp`.
    """
    msg = OccupancyGridNp() if msg is None else msg
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.info.map_load_time = stamp if made is None else made
    msg.info.resolution = grid.resolution
    msg.info.width, msg.info.height = grid.width, grid.height
    msg.info.origin.position.x, msg.info.origin.position.y = grid.origin[0], grid.origin[1]
    msg.info.origin.orientation = yaw_to_quaternion(grid.origin[2])
    msg.data = np.ascontiguousarray(grid.data, dtype=np.int8).ravel()
    return msg


MapContributionsNp = numpy_msg(MapContributions)


def contributions_to_msg(contributions, frame_id, stamp, map_began=0):
    """[mrslam.relay.Contribution] (poses in frame_id, the map that began at `map_began`, its
    map_load_time in integer ns, 0 unknown) -> mrslam/MapContributions. A contribution without
    a grid (a placement only) gets an empty map (0 x 0)."""
    msg = MapContributionsNp()
    msg.header.frame_id, msg.header.stamp = frame_id, stamp
    msg.map_began = rospy.Time(nsecs=max(0, int(map_began)))
    for c in contributions:
        m = MapContribution(robot=c.robot, via=c.via, origin=c.origin, epoch=c.epoch)
        m.pose.x, m.pose.y, m.pose.theta = c.pose
        m.stamp = rospy.Time.from_sec(max(0.0, c.stamp))
        if c.grid is not None:
            grid_to_msg(c.grid, "%s/map" % c.robot, m.stamp, msg=m.map)
        else:       # (the numpy serializer of MapContributionsNp needs an array, even empty)
            m.map.header.frame_id = "%s/map" % c.robot
            m.map.data = np.zeros(0, dtype=np.int8)
        msg.contributions.append(m)
    return msg


def contributions_from_msg(msg, placements=False):
    """mrslam/MapContributions -> [mrslam.relay.Contribution]; ValueError on a bad entry.

    With ``placements``, an entry whose map is empty (0 x 0, no cells) is a placement only
    (its grid None: a teammate's placement of this robot's map frame, on ``<j>/maps``);
    otherwise it is a bad entry."""
    out = []
    for m in msg.contributions:
        pose = (m.pose.x, m.pose.y, m.pose.theta)
        if (not m.robot or not all(math.isfinite(v) for v in pose)
                or not MapStart.valid_epoch(m.epoch, zero_ok=True)):
            raise ValueError("contribution of [%s] with pose %r, epoch %r (a robot name, a finite pose and "
                             "an epoch within 0..%g s needed)" % (m.robot, pose, m.epoch, MapStart.EPOCH_MAX))
        empty = m.map.info.width == 0 and m.map.info.height == 0 and len(m.map.data) == 0
        grid = None if placements and empty else grid_from_msg(m.map)
        out.append(Contribution(m.robot, m.via, pose, m.stamp.to_sec(), grid, m.origin, m.epoch))
    return out
