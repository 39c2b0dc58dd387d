image: meet3_robot_0.pgm
resolution: 0.05000000074505806
origin: [-0.6999999940395352, -4.549999994039535, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
