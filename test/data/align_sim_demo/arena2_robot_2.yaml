image: arena2_robot_2.pgm
mode: trinary
resolution: 0.05
origin: [-6.75, -1.6999999999999993, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
