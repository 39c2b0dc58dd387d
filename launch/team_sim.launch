<!-- A simulated team mission: the simulator on a world plus one robot.launch per robot.
     roslaunch mrslam team_sim.launch                      (arena2, 3 robots)
     roslaunch mrslam team_sim.launch world:=$(rospack find mrslam)/worlds/arena1.world.yaml robots:=2
     One robot stack per robot_0 .. robot_(robots-1); each needs a robot of that prefix in the
     world and an entry (its loopback address 127.0.1.(k+1)) in robots_file: a count the world or
     robots_file cannot serve stops the launch at start-up (the sim, a required node, checks it),
     never a stack with no simulated robot. -->
<launch>
  <arg name="world" default="$(find mrslam)/worlds/arena2.world.yaml"/>
  <arg name="robots" default="3" doc="robot stacks robot_0 .. robot_(robots-1), 1 to 4 (this file); the default world, arena2, has 3 robots, arena1 and far_start 2. Each needs a robot of its prefix in the world and an entry in robots_file (config/robots.yaml: robot_0 .. robot_2): the sim checks both at start-up and stops the launch, naming the count to pass"/>
  <arg name="robots_file" default="$(find mrslam)/config/robots.yaml"/>
  <arg name="real_time_factor" default="1.0"/>
  <arg name="seed" default="0"/>                    <!-- the simulator's and every SLAM node's seed -->
  <arg name="olsrd_plugin" default="txtinfo"/>      <!-- txtinfo | jsoninfo: served by the sim, polled by the robots -->
  <arg name="olsrd_port" default="" doc="olsrd info port; empty: the plugin's default, 2006 txtinfo, 9090 jsoninfo"/>
  <arg name="filter" default="true"/>
  <arg name="slam_overlay" default="$(find mrslam)/config/slam_sim.yaml"/>
  <arg name="team_params" default="$(find mrslam)/config/team.yaml"/>
  <arg name="duration" default="0"/>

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
