"""filter node: the mutual-detection laser filter (seed section 3.6).

Republishes ``scan`` (remapped to the raw ``base_scan``) as ``scan_filtered``
at the scan's own rate, with every beam that hits a teammate's body (circle
of the robot table's radius plus ``~margin``) set to NaN (REP 117: invalid).

Teammate poses come from ``<mate>/pose`` (published by map_exchange, in the
teammate's own map frame) and are brought into this robot's map through the
merger's placement of the teammate's map (its accepted alignment, or a
teammate's relayed placement composed with it), i.e. the tf from
``~map_frame`` to the teammate's map frame as the merger publishes it
(``mate_frame_format``). A teammate without a recent pose or without a
placement is not filtered; with no
teammate in view the scan passes through unchanged. The teammates it
filters are also published as ``teammate_poses`` (geometry_msgs/PoseArray in
``~map_frame``) for rviz.
"""

import numpy as np
import rospy
import tf2_ros
from geometry_msgs.msg import Pose, PoseArray, PoseStamped
from sensor_msgs.msg import LaserScan

from mrslam.msg import Team
from mrslam.geometry import compose as _compose
from mrslam.mutual_filter import mask_scan
from mrslam.nodes.rosconv import quaternion_to_yaw, robot_table_from_params, yaw_to_quaternion
from mrslam.nodes.shutdown import quiet_at_shutdown

# InvalidArgumentException: a scan whose frame_id tf2 refuses ("" or one with a leading '/')
TF_ERRORS = (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException,
             tf2_ros.InvalidArgumentException)


def _tf_pose(t):
    tr = t.transform
    return tr.translation.x, tr.translation.y, quaternion_to_yaw(tr.rotation)


class MutualFilterNode:
    def __init__(self):
        entries, self.me = robot_table_from_params("filter")
        self.radius = {e.prefix: e.radius for e in entries}
        self.enabled = bool(rospy.get_param("~enabled", True))
        self.margin = float(rospy.get_param("~margin", 0.1))
        self.pose_timeout = float(rospy.get_param("~pose_timeout", 1.0))
        self.map_frame = rospy.get_param("~map_frame", self.me.prefix + "/map")
        self.mate_frame_format = rospy.get_param("mate_frame_format", "{self}/{mate}/map")
        self.tf_buffer = tf2_ros.Buffer()
        self.tf_listener = tf2_ros.TransformListener(self.tf_buffer)
        self.poses = {}     # mate -> PoseStamped (in the mate's own map frame)
        self.subs = {}
        self.pub = rospy.Publisher("scan_filtered", LaserScan, queue_size=5)
        self.mates_pub = rospy.Publisher("teammate_poses", PoseArray, queue_size=2)
        rospy.Subscriber("team", Team, self._on_team, queue_size=5)
        rospy.Subscriber("scan", LaserScan, self._on_scan, queue_size=5)
        self.filtered_beams = 0
        rospy.loginfo("filter: %s, margin %.2f m; %s -> %s", "on" if self.enabled else "OFF (pass-through)",
                      self.margin, rospy.resolve_name("scan"), rospy.resolve_name("scan_filtered"))

    def _on_team(self, msg):
        for rs in msg.robots:
            p = rs.prefix
            if p == self.me.prefix or p not in self.radius:
                continue
            if rs.discovered and p not in self.subs:
                self.subs[p] = rospy.Subscriber("%s/pose" % p, PoseStamped, self._on_pose,
                                                callback_args=p, queue_size=2)
            elif not rs.discovered and p in self.subs:
                self.subs.pop(p).unregister()
                self.poses.pop(p, None)

    def _on_pose(self, msg, prefix):
        self.poses[prefix] = msg

    def _mates_in_map(self, stamp):
        out = []
        for p, pose in list(self.poses.items()):
            if abs((stamp - pose.header.stamp).to_sec()) > self.pose_timeout:
                continue
            frame = self.mate_frame_format.format(self=self.me.prefix, mate=p)
            try:
                t = self.tf_buffer.lookup_transform(self.map_frame, frame, rospy.Time(0))
            except TF_ERRORS:
                continue      # no accepted alignment yet: this teammate is not filtered
            q = pose.pose
            mate = _compose(_tf_pose(t), (q.position.x, q.position.y, quaternion_to_yaw(q.orientation)))
            out.append((mate[0], mate[1], self.radius[p], mate[2]))
        if out:
            pa = PoseArray()
            pa.header.stamp = stamp
            pa.header.frame_id = self.map_frame
            for x, y, _, yaw in out:
                pose = Pose()
                pose.position.x, pose.position.y = x, y
                pose.orientation = yaw_to_quaternion(yaw)
                pa.poses.append(pose)
            self.mates_pub.publish(pa)
        return [m[:3] for m in out]

    @quiet_at_shutdown      # only a publish racing the node's shutdown is harmless
    def _on_scan(self, scan):
        self._filter(scan)

    def _filter(self, scan):
        if not self.enabled or not self.poses:
            self.pub.publish(scan)
            return
        mates = self._mates_in_map(scan.header.stamp)
        if not mates:
            self.pub.publish(scan)
            return
        try:
            t = self.tf_buffer.lookup_transform(self.map_frame, scan.header.frame_id, scan.header.stamp,
                                                rospy.Duration(0.05))
        except TF_ERRORS:
            try:
                t = self.tf_buffer.lookup_transform(self.map_frame, scan.header.frame_id, rospy.Time(0))
            except TF_ERRORS as e:
                rospy.logwarn_throttle(10.0, "filter: no pose of %s in %s (%s); passing the scan "
                                             "through" % (scan.header.frame_id, self.map_frame, e))
                self.pub.publish(scan)
                return
        ranges = mask_scan(scan.ranges, scan.angle_min, scan.angle_increment, _tf_pose(t), mates,
                           self.margin)
        n = int(np.count_nonzero(np.isnan(ranges)) - np.count_nonzero(np.isnan(scan.ranges)))
        self.filtered_beams += n
        out = LaserScan()
        out.header = scan.header
        for f in ("angle_min", "angle_max", "angle_increment", "time_increment", "scan_time",
                  "range_min", "range_max", "intensities"):
            setattr(out, f, getattr(scan, f))
        out.ranges = ranges.tolist()
        self.pub.publish(out)


def main():
    rospy.init_node("filter")
    MutualFilterNode()
    rospy.spin()
