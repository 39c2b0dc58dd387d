image: meet3_robot_2.pgm
resolution: 0.05000000074505806
origin: [-2.549999994039535, -4.499999994039534, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
