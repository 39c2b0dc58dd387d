# Overlay on config/slam.yaml for the simulated robots (short-range Hokuyo URG-04LX-like
# laser in small rooms): more frequent filter updates than slam_gmapping's defaults.
maxUrange: 5.5           # [m] just under the URG-04LX's 5.6 m
linearUpdate: 0.3        # [m]
angularUpdate: 0.25      # [rad]
temporalUpdate: 5.0      # [s]
map_update_interval: 2.0 # [s]
xmin: -15.0
ymin: -15.0
xmax: 15.0
ymax: 15.0
