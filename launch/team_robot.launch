<!-- One simulated robot robot_<index> of team_sim.launch / team_bag.launch: robot.launch
     polling the simulator's (or static_radio's) olsrd stand-in at the robot's own loopback
     address. Frames are robot.launch's defaults (robot_<index>/map, /odom, /base_link,
     /Global_map): the simulator and the bags publish those.
       roslaunch mrslam team_robot.launch index:=0 ip:=127.0.1.1 -->
<launch>
  <arg name="index"/>
  <arg name="ip"/>                                   <!-- robots_file's address of robot_<index> (checked) -->
  <arg name="robots_file" default="$(find mrslam)/config/robots.yaml"/>
  <arg name="olsrd_plugin" default="txtinfo"/>       <!-- txtinfo | jsoninfo -->
  <arg name="olsrd_port" default="" doc="olsrd info port; empty: the plugin's default, 2006 txtinfo, 9090 jsoninfo"/>
  <arg name="filter" default="true"/>
  <arg name="slam_overlay" default="$(find mrslam)/config/slam_sim.yaml"/>
  <arg name="team_params" default="$(find mrslam)/config/team.yaml"/>
  <arg name="seed" default="0"/>                     <!-- SLAM's random seed -->
  <include file="$(find mrslam)/launch/robot.launch">
    <arg name="robot" value="robot_$(arg index)"/>
    <arg name="robots_file" value="$(arg robots_file)"/>
    <arg name="self_ip" value="$(arg ip)"/>
    <arg name="olsrd_host" value="$(arg ip)"/>
    <arg name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
    <arg name="olsrd_port" value="$(arg olsrd_port)"/>
    <arg name="filter" value="$(arg filter)"/>
    <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
    <arg name="seed" value="$(arg seed)"/>
  </include>
</launch>
