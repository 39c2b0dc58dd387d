<?xml version="1.0"?>
<package format="3">
  <name>mrslam</name>
  <version>0.1.0</version>
  <description>
    Distributed multi-robot 2D laser SLAM with unknown initial relative poses over an
    unreliable mesh radio, after the MRSLAM dissertation (ISR, University of Coimbra, 2013):
    a gmapping-equivalent RBPF SLAM node, robot table with olsrd link monitoring,
    rendezvous map exchange, feature-based map alignment, mutual-detection laser
    filtering, occupancy-grid merging, and a multi-robot simulator with an olsrd stand-in.
  </description>
  <maintainer email="mrslam@example.org">mrslam developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>

  <build_depend>message_generation</build_depend>
  <build_depend>eigen</build_depend>
  <build_depend>zlib</build_depend>
  <build_depend>bzip2</build_depend>
  <build_export_depend>message_runtime</build_export_depend>
  <build_export_depend>eigen</build_export_depend>
  <exec_depend>message_runtime</exec_depend>

  <depend>roscpp</depend>
  <depend>rospy</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_geometry_msgs</depend>
  <depend>message_filters</depend>
  <depend>tf2_msgs</depend>
  <depend>rosbag_storage</depend>
  <depend>roslib</depend>

  <exec_depend>roslaunch</exec_depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>rviz</exec_depend>
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-numpy</exec_depend>
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-yaml</exec_depend>
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-opencv</exec_depend>

  <test_depend>rostest</test_depend>
  <test_depend>rosunit</test_depend>
  <test_depend>gtest</test_depend>
  <test_depend condition="$ROS_PYTHON_VERSION == 3">python3-pytest</test_depend>
  <test_depend condition="$ROS_PYTHON_VERSION == 3">python3-hypothesis</test_depend>
</package>
