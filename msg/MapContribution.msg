# One robot's partial map and where it is placed (mrslam map relaying, issue 5).
string robot                  # prefix of the robot whose partial SLAM map this is
string via                    # "" when the publisher placed it itself (aligned or known start
                              # poses), else the teammate whose placement it inherited (on
                              # robot_j/maps: j, the teammate that relayed it)
string origin                 # the robot whose own alignment (or known start poses) the placement
                              # rests on: the root of the chain of relays (the publisher if via
                              # is "")
geometry_msgs/Pose2D pose     # pose of robot's map frame in the publisher's map frame [m, rad]
time stamp                    # when the robot made this map (its map's map_load_time)
float64 epoch                 # when the robot's map frame began (its map_exchange started, wall
                              # clock [s]; 0 unknown): a robot that restarts begins a new frame,
                              # and maps and placements of different epochs are never combined
nav_msgs/OccupancyGrid map    # the robot's partial map, in its own map frame
