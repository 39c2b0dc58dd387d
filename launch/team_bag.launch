<!-- A team mission from recorded bags: rosbag play with -clock plus one robot.launch per
     robot. Make bags from CARMEN logs with
       rosrun mrslam carmen_to_bag LOG out.bag -split 2 [-truth CORRECTED_LOG]   (out_robot_0.bag, out_robot_1.bag)
       roslaunch mrslam team_bag.launch bags:="out_robot_0.bag out_robot_1.bag" robots:=2 [keep_alive:=true]
     The radio is not recorded: static_radio serves every robot as a good neighbour. -->
<launch>
  <arg name="bags"/>                                 <!-- space-separated bag files -->
  <arg name="robots" default="2"/>                  <!-- robot_0 .. robot_(robots-1), at most 4 -->
  <arg name="rate" default="1.0"/>                  <!-- playback speed -->
  <arg name="start_delay" default="3.0"/>           <!-- [s] wall: let the nodes come up first -->
  <arg name="keep_alive" default="false"/>          <!-- true: /clock goes on after the bags end (rosbag play -k),
                                                         so the robots finish their last exchanges -->
  <arg name="player_required" default="true"/>      <!-- the launch ends when the player does -->
  <arg name="robots_file" default="$(find mrslam)/config/robots.yaml"/>
  <arg name="olsrd_port" default="2006"/>
  <arg name="filter" default="true"/>
  <arg name="slam_overlay" default="$(find mrslam)/config/empty.yaml"/>
  <arg name="team_params" default="$(find mrslam)/config/team.yaml"/>

  <param name="/use_sim_time" value="true"/>
  <node unless="$(arg keep_alive)" pkg="rosbag" type="play" name="player" output="screen"
        required="$(arg player_required)"
        args="--clock --quiet --rate $(arg rate) --delay $(arg start_delay) $(arg bags)"/>
  <node if="$(arg keep_alive)" pkg="rosbag" type="play" name="player" output="screen"
        required="$(arg player_required)"
        args="--clock --quiet --keep-alive --rate $(arg rate) --delay $(arg start_delay) $(arg bags)"/>
  <node pkg="mrslam" type="static_radio" name="static_radio" output="screen">
    <param name="robots_file" value="$(arg robots_file)"/>
    <param name="olsrd_port" value="$(arg olsrd_port)"/>
    <param name="count" value="$(arg robots)"/>
  </node>

  <include file="$(find mrslam)/launch/team_robot.launch">
    <arg name="index" value="0"/> <arg name="ip" value="127.0.1.1"/>
    <arg name="robots_file" value="$(arg robots_file)"/> <arg name="olsrd_port" value="$(arg olsrd_port)"/>
    <arg name="filter" value="$(arg filter)"/> <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
  <include if="$(eval robots > 1)" file="$(find mrslam)/launch/team_robot.launch">
    <arg name="index" value="1"/> <arg name="ip" value="127.0.1.2"/>
    <arg name="robots_file" value="$(arg robots_file)"/> <arg name="olsrd_port" value="$(arg olsrd_port)"/>
    <arg name="filter" value="$(arg filter)"/> <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
  <include if="$(eval robots > 2)" file="$(find mrslam)/launch/team_robot.launch">
    <arg name="index" value="2"/> <arg name="ip" value="127.0.1.3"/>
    <arg name="robots_file" value="$(arg robots_file)"/> <arg name="olsrd_port" value="$(arg olsrd_port)"/>
    <arg name="filter" value="$(arg filter)"/> <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
  <include if="$(eval robots > 3)" file="$(find mrslam)/launch/team_robot.launch">
    <arg name="index" value="3"/> <arg name="ip" value="127.0.1.4"/>
    <arg name="robots_file" value="$(arg robots_file)"/> <arg name="olsrd_port" value="$(arg olsrd_port)"/>
    <arg name="filter" value="$(arg filter)"/> <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
</launch>
