<!-- One simulated robot robot_<index> of team_sim.launch / team_bag.launch: robot.launch
     polling the simulator's (or static_radio's) olsrd stand-in at the robot's own loopback
     address. Frames are robot.launch's defaults (robot_<index>/map, /odom, /base_link,
     /Global_map): the simulator and the bags publish those.
       roslaunch mrslam team_robot.launch index:=0 ip:=127.0.1.1 -->
<launch>
  <arg name="index" doc="k of robot_k (required)"/>
  <arg name="ip" doc="robots_file's address of robot_k, checked at start-up (required)"/>
  <arg name="robots_file" default="$(find mrslam)/config/robots.yaml" doc="robot table YAML (prefix, address, radius of every robot); the default lists robot_0 .. robot_2 on loopback 127.0.1.x"/>
  <arg name="olsrd_plugin" default="txtinfo" doc="txtinfo or jsoninfo: the stand-in's plugin polled"/>
  <arg name="olsrd_port" default="" doc="(optional) olsrd info port; empty: the plugin's default, 2006 txtinfo, 9090 jsoninfo"/>
  <arg name="filter" default="true" doc="true: SLAM reads the mutual-detection filter's scan_filtered; false: the raw scans"/>
  <arg name="slam_overlay" default="$(find mrslam)/config/slam_sim.yaml" doc="YAML loaded over the SLAM parameters (default config/slam_sim.yaml)"/>
  <arg name="team_params" default="$(find mrslam)/config/team.yaml" doc="YAML of the team nodes' parameters (robot_table, map_exchange, filter, merger)"/>
  <arg name="seed" default="0" doc="SLAM random seed"/>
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
