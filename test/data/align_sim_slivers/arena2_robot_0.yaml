image: arena2_robot_0.pgm
resolution: 0.05000000074505806
origin: [-1.4499999999999993, -9.2, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
