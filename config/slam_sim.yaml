# Overlay on config/slam.yaml for the simulated robots (short-range Hokuyo URG-04LX-like
# laser in small rooms): more frequent filter updates than slam_gmapping's defaults, and a
# scan-matcher score that resolves errors below one cell.
maxUrange: 5.5           # [m] just under the URG-04LX's 5.6 m
# Endpoint score exp(-d^2 / sigma), d = end point to the nearest mean hit point of the 3x3
# cells around it. GMapping's sigma 0.05 m^2 is flat over a cell (0.95 at 5 cm), which lets
# the match slide and turn by up to a cell; sigma = delta^2 (0.78 at half a cell, 0.37 at one
# cell) sees the URG's ~1 cm range noise as the error it is. With the pose at the matcher's
# optimum (proposal_at_match), on noise-free simulated data (1 particle, exact odometry) the
# filter holds the exact poses (0.001 m, 0.00 deg), where the defaults drift 4.7 deg; on the
# noisy sim bags the mean position error drops from 0.012-0.045 m to 0.004-0.018 m
# (README "### sim").
kernelSize: 1
sigma: 0.0025            # [m^2] = delta^2 for delta 0.05
proposal_at_match: true
linearUpdate: 0.3        # [m]
angularUpdate: 0.25      # [rad]
temporalUpdate: 5.0      # [s]
map_update_interval: 2.0 # [s]
xmin: -15.0
ymin: -15.0
xmax: 15.0
ymax: 15.0
