#include "mrslam/ros/msg_conversion.h"

#include <algorithm>
#include <cmath>

namespace mrslam {

LaserScan fromRos(const sensor_msgs::LaserScan& msg) {
  LaserScan s;
  s.stamp = msg.header.stamp.toSec();
  s.angle_min = msg.angle_min;
  s.angle_increment = msg.angle_increment;
  s.range_min = msg.range_min;
  s.range_max = msg.range_max;
  s.ranges.assign(msg.ranges.begin(), msg.ranges.end());
  return s;
}

void mirrorBeams(LaserScan* scan) {
  std::reverse(scan->ranges.begin(), scan->ranges.end());
  scan->angle_min = -(scan->angle_min + scan->angle_increment * (static_cast<double>(scan->ranges.size()) - 1.0));
}

Pose2 toPose2(const geometry_msgs::Transform& t) {
  const auto& q = t.rotation;
  const double yaw = std::atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z));
  return Pose2(t.translation.x, t.translation.y, yaw);
}

geometry_msgs::Transform toTransform(const Pose2& p) {
  geometry_msgs::Transform t;
  t.translation.x = p.x;
  t.translation.y = p.y;
  t.translation.z = 0.0;
  t.rotation.x = 0.0;
  t.rotation.y = 0.0;
  t.rotation.z = std::sin(p.theta / 2.0);
  t.rotation.w = std::cos(p.theta / 2.0);
  return t;
}

bool isUpsideDown(const geometry_msgs::Transform& t) {
  // z axis of the rotated frame: third column of R; its z component is 1 - 2(x^2 + y^2)
  const auto& q = t.rotation;
  return 1.0 - 2.0 * (q.x * q.x + q.y * q.y) < 0.0;
}

void toRos(const OccupancyGrid& grid, nav_msgs::OccupancyGrid* msg) {
  msg->info.resolution = static_cast<float>(grid.resolution);
  msg->info.width = static_cast<uint32_t>(grid.width);
  msg->info.height = static_cast<uint32_t>(grid.height);
  msg->info.origin.position.x = grid.origin_x;
  msg->info.origin.position.y = grid.origin_y;
  msg->info.origin.position.z = 0.0;
  msg->info.origin.orientation.w = 1.0;
  msg->data.assign(grid.data.begin(), grid.data.end());
}

}  // namespace mrslam
