image: arena2_robot_2.pgm
resolution: 0.05000000074505806
origin: [-6.3999999940395345, -1.4499999940395352, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
