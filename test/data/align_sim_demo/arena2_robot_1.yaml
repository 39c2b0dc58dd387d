image: arena2_robot_1.pgm
mode: trinary
resolution: 0.05
origin: [-7.05, -6.299999999999999, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
