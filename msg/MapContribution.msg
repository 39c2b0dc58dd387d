# One robot's partial map and where it is placed (mrslam map relaying, issue 5).
string robot                  # prefix of the robot whose partial SLAM map this is
string via                    # "" when the publisher placed it itself (aligned or known start
                              # poses), else the teammate whose placement it inherited
geometry_msgs/Pose2D pose     # pose of robot's map frame in the publisher's map frame [m, rad]
time stamp                    # when the robot made this map (its map's map_load_time)
nav_msgs/OccupancyGrid map    # the robot's partial map, in its own map frame
