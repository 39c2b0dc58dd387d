# Robot table (seed Table 3.2): every possible teammate, IP -> prefix.
# Default addresses are per-robot loopback addresses (127.0.1.x), served by the
# simulator's olsrd stand-in; see config/robots_isr.yaml for the seed's real IPs.
#   prefix: namespace and frame prefix of the robot
#   ip:     IPv4 address of the robot on the mesh network
#   radius: body radius [m], used by the mutual-detection filter
robots:
  - {prefix: robot_0, ip: 127.0.1.1, radius: 0.25}
  - {prefix: robot_1, ip: 127.0.1.2, radius: 0.25}
  - {prefix: robot_2, ip: 127.0.1.3, radius: 0.25}
