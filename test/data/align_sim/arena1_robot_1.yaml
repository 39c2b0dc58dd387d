image: arena1_robot_1.pgm
resolution: 0.05000000074505806
origin: [-1.1499999940395362, -2.049999994039535, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
