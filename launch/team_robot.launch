<!-- One simulated robot robot_<index> of team_sim.launch: robot.launch polling the
     simulator's olsrd stand-in at the robot's own loopback address. -->
<launch>
  <arg name="index"/>
  <arg name="ip"/>
  <arg name="robots_file" default="$(find mrslam)/config/robots.yaml"/>
  <arg name="olsrd_port" default="2006"/>
  <arg name="filter" default="true"/>
  <arg name="slam_overlay" default="$(find mrslam)/config/slam_sim.yaml"/>
  <arg name="team_params" default="$(find mrslam)/config/team.yaml"/>
  <include file="$(find mrslam)/launch/robot.launch">
    <arg name="robot" value="robot_$(arg index)"/>
    <arg name="robots_file" value="$(arg robots_file)"/>
    <arg name="olsrd_host" value="$(arg ip)"/>
    <arg name="olsrd_port" value="$(arg olsrd_port)"/>
    <arg name="filter" value="$(arg filter)"/>
    <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
</launch>
