"""Message <-> core conversions, in one place (cartographer_ros msg_conversion style)."""

import math

import numpy as np
from geometry_msgs.msg import Quaternion
from nav_msgs.msg import OccupancyGrid
from rospy.numpy_msg import numpy_msg

from mrslam.mapio import Grid

# OccupancyGrid whose data field is a numpy array: (de)serialises big grids
# without building Python lists. Same wire type and md5 as nav_msgs/OccupancyGrid.
OccupancyGridNp = numpy_msg(OccupancyGrid)


def robot_table_from_params(node):
    """(entries, self entry) from ~robots_file and ~self_prefix / ~self_ip; exits on bad input."""
    import rospy
    from mrslam import team
    try:
        entries = team.load_robot_table(rospy.get_param("~robots_file"))
        return entries, team.find_self(entries, rospy.get_param("~self_prefix", ""),
                                       rospy.get_param("~self_ip", ""))
    except (KeyError, team.RobotTableError) as e:
        rospy.logfatal("%s: %s (set ~robots_file and ~self_prefix or ~self_ip)", node, e)
        raise SystemExit(1)


def yaw_to_quaternion(yaw):
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0))


def quaternion_to_yaw(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def grid_from_msg(msg):
    """nav_msgs/OccupancyGrid -> mrslam.mapio.Grid (raises ValueError on inconsistent sizes)."""
    info = msg.info
    n = info.width * info.height
    if len(msg.data) != n:
        raise ValueError("OccupancyGrid data has %d cells, info says %dx%d"
                         % (len(msg.data), info.width, info.height))
    data = np.asarray(msg.data, dtype=np.int8).reshape(info.height, info.width).copy()
    o = info.origin
    return Grid(data, info.resolution, (o.position.x, o.position.y, quaternion_to_yaw(o.orientation)),
                frame_id=msg.header.frame_id)


def grid_to_msg(grid, frame_id, stamp):
    msg = OccupancyGridNp()
    msg.header.frame_id = frame_id
    msg.header.stamp = stamp
    msg.info.map_load_time = stamp
    msg.info.resolution = grid.resolution
    msg.info.width, msg.info.height = grid.width, grid.height
    msg.info.origin.position.x, msg.info.origin.position.y = grid.origin[0], grid.origin[1]
    msg.info.origin.orientation = yaw_to_quaternion(grid.origin[2])
    msg.data = np.ascontiguousarray(grid.data, dtype=np.int8).ravel()
    return msg
