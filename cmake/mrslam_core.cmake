# mrslam_core: the ROS-free RBPF core (C++17, Eigen only), the CARMEN reader, the offline
# runner and their gtests. Included by the top-level CMakeLists.txt after catkin_package() and
# include_directories(include ${catkin_INCLUDE_DIRS} ${EIGEN3_INCLUDE_DIR}).

get_filename_component(MRSLAM_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)

find_package(ZLIB REQUIRED)
find_package(BZip2 REQUIRED)
find_package(Threads REQUIRED)

add_library(mrslam_core
  ${MRSLAM_ROOT}/src/core/grid_map.cpp
  ${MRSLAM_ROOT}/src/core/odometry_calibration.cpp
  ${MRSLAM_ROOT}/src/core/odometry_source.cpp
  ${MRSLAM_ROOT}/src/core/options.cpp
  ${MRSLAM_ROOT}/src/core/rbpf_slam.cpp
  ${MRSLAM_ROOT}/src/core/scan_matcher.cpp
  ${MRSLAM_ROOT}/src/core/scan_placement.cpp
  ${MRSLAM_ROOT}/src/core/thread_pool.cpp
)
set_target_properties(mrslam_core PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON POSITION_INDEPENDENT_CODE ON)
target_include_directories(mrslam_core PUBLIC ${MRSLAM_ROOT}/include ${EIGEN3_INCLUDE_DIR})
target_compile_options(mrslam_core PRIVATE -O2 -Wall -Wextra)
target_link_libraries(mrslam_core Threads::Threads)

# CARMEN log reader: separate so that mrslam_core stays Eigen-only.
add_library(mrslam_carmen ${MRSLAM_ROOT}/src/core/carmen_log.cpp)
set_target_properties(mrslam_carmen PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON POSITION_INDEPENDENT_CODE ON)
target_include_directories(mrslam_carmen PRIVATE ${ZLIB_INCLUDE_DIRS} ${BZIP2_INCLUDE_DIR})
target_compile_options(mrslam_carmen PRIVATE -O2 -Wall -Wextra)
target_link_libraries(mrslam_carmen mrslam_core ${ZLIB_LIBRARIES} ${BZIP2_LIBRARIES})

add_executable(slam_offline ${MRSLAM_ROOT}/src/core/slam_offline_main.cpp)
set_target_properties(slam_offline PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
target_compile_options(slam_offline PRIVATE -O2 -Wall -Wextra)
target_compile_definitions(slam_offline PRIVATE MRSLAM_DEFAULT_PARAMS="${MRSLAM_ROOT}/config/slam.yaml")
target_link_libraries(slam_offline mrslam_carmen mrslam_core)
if(DEFINED CATKIN_DEVEL_PREFIX AND DEFINED CATKIN_PACKAGE_BIN_DESTINATION)
  set_target_properties(slam_offline PROPERTIES
    RUNTIME_OUTPUT_DIRECTORY ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION})
endif()

if(DEFINED CATKIN_PACKAGE_LIB_DESTINATION)
  install(TARGETS mrslam_core mrslam_carmen
    ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    RUNTIME DESTINATION ${CATKIN_GLOBAL_BIN_DESTINATION})
  install(TARGETS slam_offline RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
  install(DIRECTORY ${MRSLAM_ROOT}/include/mrslam/core/
    DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION}/core FILES_MATCHING PATTERN "*.h")
endif()

if(CATKIN_ENABLE_TESTING)
  set(MRSLAM_CORE_TESTS grid_map motion_model scan_matcher resampling rbpf_slam bad_scans options carmen_log
    scan_placement odometry_calibration odometry_source
    real_log)
  foreach(t ${MRSLAM_CORE_TESTS})
    catkin_add_gtest(test_core_${t} ${MRSLAM_ROOT}/test/gtest/test_${t}.cpp)
    if(TARGET test_core_${t})
      set_target_properties(test_core_${t} PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
      target_compile_options(test_core_${t} PRIVATE -O2)
      target_compile_definitions(test_core_${t} PRIVATE MRSLAM_SOURCE_DIR="${MRSLAM_ROOT}")
      target_link_libraries(test_core_${t} mrslam_carmen mrslam_core GTest::gtest_main)
    endif()
  endforeach()
  # Runs the slam_offline binary itself on the committed CSAIL slice.
  catkin_add_gtest(test_core_slam_offline ${MRSLAM_ROOT}/test/gtest/test_slam_offline.cpp)
  if(TARGET test_core_slam_offline)
    set_target_properties(test_core_slam_offline PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
    target_compile_definitions(test_core_slam_offline PRIVATE MRSLAM_SOURCE_DIR="${MRSLAM_ROOT}"
      MRSLAM_SLAM_OFFLINE="$<TARGET_FILE:slam_offline>")
    target_link_libraries(test_core_slam_offline GTest::gtest_main)
    add_dependencies(test_core_slam_offline slam_offline)
  endif()
endif()
