/**
 * @file msg_conversion.h
 * @brief ROS message <-> mrslam core conversions, kept in one place.
 */
#ifndef MRSLAM_ROS_MSG_CONVERSION_H
#define MRSLAM_ROS_MSG_CONVERSION_H

#include <geometry_msgs/Transform.h>
#include <nav_msgs/OccupancyGrid.h>
#include <sensor_msgs/LaserScan.h>

#include "mrslam/core/grid_map.h"
#include "mrslam/core/scan_matcher.h"
#include "mrslam/core/types.h"

namespace mrslam {

/** @brief sensor_msgs/LaserScan -> core scan (ranges copied as is, REP 117 values kept). */
LaserScan fromRos(const sensor_msgs::LaserScan& msg);

/**
 * @brief Mirrors the beams of a scan from an upside-down laser (isUpsideDown()) so that they are
 * counter-clockwise in an upright frame: ranges reversed, angle_min = -(last beam's angle).
 */
void mirrorBeams(LaserScan* scan);

/** @brief 2D pose (x, y, yaw) of a transform; roll and pitch are ignored. */
Pose2 toPose2(const geometry_msgs::Transform& t);

/** @brief 2D pose -> transform in the plane z = 0. */
geometry_msgs::Transform toTransform(const Pose2& p);

/** @brief True if the transform flips the laser upside down (its z axis points down). */
bool isUpsideDown(const geometry_msgs::Transform& t);

/** @brief core grid -> nav_msgs/OccupancyGrid (header left to the caller). */
void toRos(const OccupancyGrid& grid, nav_msgs::OccupancyGrid* msg);

}  // namespace mrslam

#endif  // MRSLAM_ROS_MSG_CONVERSION_H
