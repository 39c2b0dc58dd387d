# The seed dissertation's robot table (ISR-UC, Table 3.2) as data for a real
# deployment. Nothing in tests or the demo connects to these addresses.
robots:
  - {prefix: robot_0, ip: 10.234.100.19, radius: 0.25}
  - {prefix: robot_1, ip: 10.234.100.20, radius: 0.25}
  - {prefix: robot_2, ip: 10.234.100.21, radius: 0.25}
