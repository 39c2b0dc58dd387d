cmake_minimum_required(VERSION 3.10)
project(mrslam)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(catkin REQUIRED COMPONENTS
  roscpp
  rospy
  std_msgs
  geometry_msgs
  sensor_msgs
  nav_msgs
  rosgraph_msgs
  tf2
  tf2_ros
  tf2_geometry_msgs
  message_filters
  message_generation
)
find_package(Eigen3 REQUIRED)
find_package(ZLIB REQUIRED)
find_package(BZip2 REQUIRED)
find_package(Threads REQUIRED)

catkin_python_setup()

add_message_files(FILES
  RobotState.msg
  Team.msg
  NeighbourQuality.msg
  WifiNeighbours.msg
  MapPacket.msg
  MapAck.msg
  MapContribution.msg
  MapContributions.msg
)
add_service_files(FILES
  AlignMaps.srv
)
generate_messages(DEPENDENCIES std_msgs geometry_msgs nav_msgs)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES mrslam_core
  CATKIN_DEPENDS roscpp rospy std_msgs geometry_msgs sensor_msgs nav_msgs tf2 tf2_ros message_filters message_runtime
  DEPENDS EIGEN3
)

include_directories(include ${catkin_INCLUDE_DIRS} ${EIGEN3_INCLUDE_DIR})

# C++ SLAM core, its binaries and gtests.
option(MRSLAM_WITH_CORE "Build the C++ SLAM core, its node and its tests" ON)
if(MRSLAM_WITH_CORE)
  include(cmake/mrslam_core.cmake OPTIONAL)
  add_executable(slam_node src/ros/slam_node.cpp src/ros/msg_conversion.cpp)
  target_compile_options(slam_node PRIVATE -O2 -Wall -Wextra)
  target_link_libraries(slam_node mrslam_core ${catkin_LIBRARIES})
  add_dependencies(slam_node ${${PROJECT_NAME}_EXPORTED_TARGETS} ${catkin_EXPORTED_TARGETS})
  install(TARGETS slam_node RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  install(DIRECTORY include/mrslam/ros/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION}/ros)
  # slam_offline reads ROS bags too (rosbag_storage + tf2, no roscore) and finds the package's
  # config/slam.yaml through roslib.
  find_package(rosbag_storage REQUIRED)
  find_package(roslib REQUIRED)
  find_package(tf2_msgs REQUIRED)
  add_library(mrslam_bag src/ros/bag_source.cpp src/ros/msg_conversion.cpp)
  target_compile_options(mrslam_bag PRIVATE -O2 -Wall -Wextra)
  target_include_directories(mrslam_bag PUBLIC ${rosbag_storage_INCLUDE_DIRS} ${roslib_INCLUDE_DIRS}
    ${tf2_msgs_INCLUDE_DIRS})
  target_link_libraries(mrslam_bag mrslam_carmen ${rosbag_storage_LIBRARIES} ${roslib_LIBRARIES} ${catkin_LIBRARIES})
  target_compile_definitions(slam_offline PRIVATE MRSLAM_WITH_ROSBAG)
  target_link_libraries(slam_offline mrslam_bag)
  install(TARGETS mrslam_bag
    ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
  if(CATKIN_ENABLE_TESTING)
    catkin_add_gtest(test_core_bag_source test/gtest/test_bag_source.cpp)
    if(TARGET test_core_bag_source)
      target_compile_definitions(test_core_bag_source PRIVATE MRSLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
      target_link_libraries(test_core_bag_source mrslam_bag GTest::gtest_main)
    endif()
  endif()
endif()

# Python nodes and tools: every file in scripts/ (most are thin wrappers of src/mrslam).
file(GLOB MRSLAM_SCRIPTS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/scripts/*)
catkin_install_python(PROGRAMS ${MRSLAM_SCRIPTS}
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

install(DIRECTORY launch config worlds rviz
  DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  find_package(roslaunch REQUIRED)
  # every launch file, with the arguments it requires (same list as tools/run_tests.py)
  roslaunch_add_file_check(launch/sim.launch USE_TEST_DEPENDENCIES)
  roslaunch_add_file_check(launch/team_sim.launch USE_TEST_DEPENDENCIES)
  roslaunch_add_file_check(launch/robot.launch USE_TEST_DEPENDENCIES robot:=robot_0)
  roslaunch_add_file_check(launch/team_robot.launch USE_TEST_DEPENDENCIES index:=0 ip:=127.0.1.1)
  roslaunch_add_file_check(launch/rviz.launch USE_TEST_DEPENDENCIES)
  roslaunch_add_file_check(launch/team_bag.launch USE_TEST_DEPENDENCIES bags:=none.bag)
  file(GLOB MRSLAM_ROSTESTS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/test/rostest/*.test)
  foreach(rostest_file ${MRSLAM_ROSTESTS})
    add_rostest(${rostest_file})
  endforeach()
endif()
