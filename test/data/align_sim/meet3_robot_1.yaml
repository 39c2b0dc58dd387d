image: meet3_robot_1.pgm
resolution: 0.05000000074505806
origin: [-0.6999999940395352, -0.6499999940395345, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
