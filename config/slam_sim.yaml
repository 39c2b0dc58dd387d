# Overlay on config/slam.yaml for the simulated robots (short-range Hokuyo URG-04LX-like
# laser in small rooms): more frequent filter updates than slam_gmapping's defaults.
maxUrange: 5.5           # [m] just under the URG-04LX's 5.6 m
# Endpoint search window: the URG's range error (~1 cm) and beam spacing (0.35 deg: <= 3.4 cm
# at 5.6 m) are below one 5 cm cell, so an endpoint is matched in its own cell. The default 1
# (3x3 cells, with sigma 0.05 a score that is flat over +-7 cm) lets the hill climber slide:
# on noise-free simulated scans and odometry, arena2 robot_0, 1 particle: 7.3 deg / 0.46 m
# drift with 1, 0.5 deg / 0.04 m with 0 (README "### sim").
kernelSize: 0
linearUpdate: 0.3        # [m]
angularUpdate: 0.25      # [rad]
temporalUpdate: 5.0      # [s]
map_update_interval: 2.0 # [s]
xmin: -15.0
ymin: -15.0
xmax: 15.0
ymax: 15.0
