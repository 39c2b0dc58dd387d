image: far_start_robot_1.pgm
resolution: 0.05000000074505806
origin: [-1.1499999999999986, -4.049999999999999, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
