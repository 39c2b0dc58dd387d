# The robot table with link states, published latched on change by robot_table.
Header header
string self_prefix
RobotState[] robots
