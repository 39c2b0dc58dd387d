<!-- A simulated team mission: the simulator on a world plus one robot.launch per robot.
     roslaunch mrslam team_sim.launch                      (arena2, 3 robots)
     roslaunch mrslam team_sim.launch world:=$(rospack find mrslam)/worlds/arena1.world.yaml robots:=2
     One robot stack per robot_0 .. robot_(robots-1); each needs a robot of that prefix in the
     world and an entry (its loopback address 127.0.1.(k+1)) in robots_file: a count the world or
     robots_file cannot serve stops the launch at start-up (the sim, a required node, checks it),
     never a stack with no simulated robot. -->
<launch>
  <arg name="world" default="$(find mrslam)/worlds/arena2.world.yaml" doc="world YAML of worlds/ (arena1, arena2, meet3, far_start)"/>
  <arg name="robots" default="3" doc="robot stacks robot_0 .. robot_(robots-1), 1 to 4 (this file); the default world, arena2, has 3 robots, arena1 and far_start 2. Each needs a robot of its prefix in the world and an entry in robots_file (config/robots.yaml: robot_0 .. robot_2): the sim checks both at start-up and stops the launch, naming the count to pass"/>
  <arg name="robots_file" default="$(find mrslam)/config/robots.yaml" doc="robot table YAML (prefix, address, radius of every robot); the default lists robot_0 .. robot_2 on loopback 127.0.1.x"/>
  <arg name="real_time_factor" default="1.0" doc="sim speed against wall time; 0: as fast as possible"/>
  <arg name="seed" default="0" doc="the simulator's and every SLAM node's seed"/>
  <arg name="olsrd_plugin" default="txtinfo" doc="txtinfo or jsoninfo: served by the sim, polled by the robots"/>
  <arg name="olsrd_port" default="" doc="(optional) olsrd info port; empty: the plugin's default, 2006 txtinfo, 9090 jsoninfo"/>
  <arg name="filter" default="true" doc="true: SLAM reads the mutual-detection filter's scan_filtered; false: the raw scans"/>
  <arg name="slam_overlay" default="$(find mrslam)/config/slam_sim.yaml" doc="YAML loaded over slam_params for every SLAM node (config/empty.yaml: nothing; config/slam_sim.yaml: the simulated robots' settings)"/>
  <arg name="team_params" default="$(find mrslam)/config/team.yaml" doc="YAML of the team nodes' parameters (robot_table, map_exchange, filter, merger)"/>
  <arg name="duration" default="0" doc="sim seconds to run, then stop; 0: until killed"/>

  <include file="$(find mrslam)/launch/sim.launch">
    <arg name="world" value="$(arg world)"/>
    <arg name="robots_file" value="$(arg robots_file)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
    <arg name="olsrd_port" value="$(arg olsrd_port)"/>
    <arg name="duration" value="$(arg duration)"/>
    <!-- the robots drive off once every SLAM node has built its first map (its map frame is
         the odometry frame at its first scan) -->
    <arg name="start_after_topic" value="/{prefix}/map_metadata"/>
    <arg name="start_robots" value="$(arg robots)"/>
    <arg name="team_robots" value="$(arg robots)"/>
  </include>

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
