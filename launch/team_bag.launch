<!-- A team mission from recorded bags: rosbag play with clock plus one robot.launch per
     robot. Make bags from a CARMEN log with carmen_to_bag (the command is in the doc of arg
     "bags", shown by roslaunch mrslam team_bag.launch with the ros-args option: an XML
     comment cannot hold the double dash of its options), then e.g.
       roslaunch mrslam team_bag.launch bags:="out_robot_0.bag out_robot_1.bag" robots:=2 keep_alive:=true
     Relative bag paths are taken from the directory roslaunch was started in (bag_dir); a
     missing bag stops the launch with an error naming it and where it was looked for. The
     radio is not recorded: static_radio serves every robot as a good neighbour. -->
<launch>
  <arg name="bags" doc="space-separated bag files, e.g. from: rosrun mrslam carmen_to_bag LOG out.bag --split 2 [--truth CORRECTED_LOG]  (writes out_robot_0.bag, out_robot_1.bag, out.truth.yaml)"/>
  <arg name="bag_dir" default="$(optenv PWD)" doc="directory relative bag paths are taken from (default: the shell's, $PWD; roslaunch runs nodes in $ROS_HOME)"/>
  <arg name="robots" default="2" doc="robot stacks robot_0 .. robot_(robots-1), one per bag: at most 4 (this file) and at most robots_file's entries"/>
  <arg name="rate" default="1.0" doc="playback speed (rosbag play -r)"/>
  <arg name="start_delay" default="3.0" doc="wall seconds before playback starts: lets the nodes come up"/>
  <arg name="keep_alive" default="false" doc="true: /clock goes on after the bags end (rosbag play -k), so the robots finish their last exchanges"/>
  <arg name="player_required" default="true" doc="true: the launch ends when the player does"/>
  <arg name="robots_file" default="$(find mrslam)/config/robots.yaml" doc="robot table YAML (prefix, address, radius of every robot); the default lists robot_0 .. robot_2 on loopback 127.0.1.x"/>
  <arg name="olsrd_plugin" default="txtinfo" doc="txtinfo or jsoninfo: served by static_radio, polled by the robots"/>
  <arg name="olsrd_port" default="" doc="(optional) olsrd info port; empty: the plugin's default, 2006 txtinfo, 9090 jsoninfo"/>
  <arg name="seed" default="0" doc="every SLAM node's seed"/>
  <arg name="filter" default="true" doc="true: SLAM reads the mutual-detection filter's scan_filtered; false: the raw scans"/>
  <arg name="slam_overlay" default="$(find mrslam)/config/empty.yaml" doc="YAML loaded over slam_params for every SLAM node (config/empty.yaml: nothing; config/slam_sim.yaml: the simulated robots' settings)"/>
  <arg name="team_params" default="$(find mrslam)/config/team.yaml" doc="YAML of the team nodes' parameters (robot_table, map_exchange, filter, merger)"/>

  <param name="/use_sim_time" value="true"/>
  <!-- scripts/bag_player: checks the bags, then execs rosbag play with these options -->
  <node unless="$(arg keep_alive)" pkg="mrslam" type="bag_player" name="player" output="screen"
        required="$(arg player_required)"
        args="--dir '$(arg bag_dir)' --bags '$(arg bags)' --clock --quiet --rate $(arg rate) --delay $(arg start_delay)"/>
  <node if="$(arg keep_alive)" pkg="mrslam" type="bag_player" name="player" output="screen"
        required="$(arg player_required)"
        args="--dir '$(arg bag_dir)' --bags '$(arg bags)' --clock --quiet --keep-alive --rate $(arg rate) --delay $(arg start_delay)"/>
  <node pkg="mrslam" type="static_radio" name="static_radio" output="screen">
    <param name="robots_file" value="$(arg robots_file)"/>
    <param name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
    <param name="olsrd_port" value="$(arg olsrd_port)"/>
    <param name="count" value="$(arg robots)"/>
  </node>

  <include file="$(find mrslam)/launch/team_robot.launch">
    <arg name="index" value="0"/> <arg name="ip" value="127.0.1.1"/>
    <arg name="robots_file" value="$(arg robots_file)"/> <arg name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
    <arg name="olsrd_port" value="$(arg olsrd_port)"/> <arg name="seed" value="$(arg seed)"/>
    <arg name="filter" value="$(arg filter)"/> <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
  <include if="$(eval robots > 1)" file="$(find mrslam)/launch/team_robot.launch">
    <arg name="index" value="1"/> <arg name="ip" value="127.0.1.2"/>
    <arg name="robots_file" value="$(arg robots_file)"/> <arg name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
    <arg name="olsrd_port" value="$(arg olsrd_port)"/> <arg name="seed" value="$(arg seed)"/>
    <arg name="filter" value="$(arg filter)"/> <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
  <include if="$(eval robots > 2)" file="$(find mrslam)/launch/team_robot.launch">
    <arg name="index" value="2"/> <arg name="ip" value="127.0.1.3"/>
    <arg name="robots_file" value="$(arg robots_file)"/> <arg name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
    <arg name="olsrd_port" value="$(arg olsrd_port)"/> <arg name="seed" value="$(arg seed)"/>
    <arg name="filter" value="$(arg filter)"/> <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
  <include if="$(eval robots > 3)" file="$(find mrslam)/launch/team_robot.launch">
    <arg name="index" value="3"/> <arg name="ip" value="127.0.1.4"/>
    <arg name="robots_file" value="$(arg robots_file)"/> <arg name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
    <arg name="olsrd_port" value="$(arg olsrd_port)"/> <arg name="seed" value="$(arg seed)"/>
    <arg name="filter" value="$(arg filter)"/> <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
</launch>
