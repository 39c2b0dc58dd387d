<!-- Everything one robot runs, in its own namespace (seed Figure 3.1): mutual-detection
     filter -> SLAM -> robot table + map exchange -> merger. This is what a user starts
     on each real robot, e.g.
       roslaunch mrslam robot.launch robot:=robot_1 master_mode:=multi
       roslaunch mrslam robot.launch robot:=robot_1 master_mode:=multi robots_file:=$(rospack find mrslam)/config/robots_isr.yaml self_ip:=10.234.100.20
     Frames are prefixed by parameters (tf2 has no tf_prefix): by default robot/map,
     robot/odom, robot/base_link, robot/Global_map (args map_frame, odom_frame, base_frame,
     global_frame). -->
<launch>
  <arg name="robot" doc="this robot's prefix, e.g. robot_1: the namespace and the frames' prefix (required)"/>
  <arg name="robots_file" default="$(find mrslam)/config/robots.yaml" doc="robot table YAML (prefix, address, radius of every robot); the default lists robot_0 .. robot_2 on loopback 127.0.1.x"/>
  <arg name="self_ip" default="" doc="(optional) this robot's address: must be robots_file's address for robot (checked at start-up, an error otherwise); empty: found by prefix alone"/>
  <arg name="olsrd_host" default="127.0.0.1" doc="address of the olsrd whose txtinfo or jsoninfo plugin is polled"/>
  <arg name="olsrd_plugin" default="txtinfo" doc="txtinfo or jsoninfo: the olsrd plugin polled"/>
  <arg name="olsrd_port" default="" doc="(optional) olsrd info port; empty: the plugin's default, 2006 txtinfo, 9090 jsoninfo"/>
  <arg name="master_mode" default="single" doc="single: one ROS graph for the team (simulation, bags); multi: one roscore per robot, maps and poses over TCP between the robot table addresses"/>
  <arg name="slam_params" default="$(find mrslam)/config/slam.yaml" doc="SLAM parameters YAML (slam_gmapping names and defaults)"/>
  <arg name="slam_overlay" default="$(find mrslam)/config/empty.yaml" doc="YAML loaded over slam_params for every SLAM node (config/empty.yaml: nothing; config/slam_sim.yaml: the simulated robots' settings)"/>
  <arg name="team_params" default="$(find mrslam)/config/team.yaml" doc="YAML of the team nodes' parameters (robot_table, map_exchange, filter, merger)"/>
  <arg name="scan_topic" default="base_scan" doc="the raw laser topic, in the robot's namespace"/>
  <arg name="filter" default="true" doc="true: SLAM reads the mutual-detection filter's scan_filtered; false: the raw scans"/>
  <arg name="seed" default="0" doc="SLAM random seed (overrides the one in slam_params)"/>
  <arg name="base_frame" default="$(arg robot)/base_link" doc="robot frame (default robot/base_link)"/>
  <arg name="odom_frame" default="$(arg robot)/odom" doc="odometry frame (default robot/odom)"/>
  <arg name="map_frame" default="$(arg robot)/map" doc="this robot's partial map frame (default robot/map)"/>
  <arg name="global_frame" default="$(arg robot)/Global_map" doc="frame of the merged global map (default robot/Global_map)"/>

  <group ns="$(arg robot)">
    <rosparam command="load" file="$(arg team_params)"/>
    <!-- teammates' frames: unique per observer in one tf tree, the teammate's own in multi-master -->
    <param if="$(eval master_mode == 'single')" name="mate_frame_format" value="{self}/{mate}/map"/>
    <param if="$(eval master_mode == 'multi')" name="mate_frame_format" value="{mate}/map"/>

    <node pkg="mrslam" type="robot_table" name="robot_table" output="screen">
      <param name="robots_file" value="$(arg robots_file)"/>
      <param name="self_prefix" value="$(arg robot)"/>
      <param name="self_ip" value="$(arg self_ip)"/>
      <param name="olsrd_host" value="$(arg olsrd_host)"/>
      <param name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
      <param name="olsrd_port" value="$(arg olsrd_port)"/>
    </node>

    <node pkg="mrslam" type="map_exchange" name="map_exchange" output="screen">
      <param name="robots_file" value="$(arg robots_file)"/>
      <param name="self_prefix" value="$(arg robot)"/>
      <param name="self_ip" value="$(arg self_ip)"/>
      <param name="mode" value="$(arg master_mode)"/>
      <param name="map_frame" value="$(arg map_frame)"/>
      <param name="base_frame" value="$(arg base_frame)"/>
    </node>

    <node pkg="mrslam" type="mutual_filter" name="filter" output="screen">
      <param name="robots_file" value="$(arg robots_file)"/>
      <param name="self_prefix" value="$(arg robot)"/>
      <param name="self_ip" value="$(arg self_ip)"/>
      <param name="enabled" value="$(arg filter)"/>
      <param name="map_frame" value="$(arg map_frame)"/>
      <remap from="scan" to="$(arg scan_topic)"/>
    </node>

    <node pkg="mrslam" type="slam_node" name="slam" output="screen">
      <rosparam command="load" file="$(arg slam_params)"/>
      <rosparam command="load" file="$(arg slam_overlay)"/>
      <param name="seed" value="$(arg seed)"/>
      <param name="base_frame" value="$(arg base_frame)"/>
      <param name="odom_frame" value="$(arg odom_frame)"/>
      <param name="map_frame" value="$(arg map_frame)"/>
      <remap from="scan" to="scan_filtered"/>
    </node>

    <node pkg="mrslam" type="map_merger" name="merger" output="screen">
      <param name="robots_file" value="$(arg robots_file)"/>
      <param name="self_prefix" value="$(arg robot)"/>
      <param name="self_ip" value="$(arg self_ip)"/>
      <param name="map_frame" value="$(arg map_frame)"/>
      <param name="global_frame" value="$(arg global_frame)"/>
    </node>
  </group>
</launch>
