<!-- A simulated team mission: the simulator on a world plus one robot.launch per robot.
     roslaunch mrslam team_sim.launch world:=$(rospack find mrslam)/worlds/arena1.world.yaml
     roslaunch mrslam team_sim.launch world:=$(rospack find mrslam)/worlds/arena2.world.yaml robots:=2
     One robot stack per robot_0 .. robot_(robots-1); each needs a robot of that prefix in the
     world and an entry (its loopback address 127.0.1.(k+1)) in robots_file: a count the world or
     robots_file cannot serve is an error at start-up, never a stack with no simulated robot. -->
<launch>
  <arg name="world" default="$(find mrslam)/worlds/arena2.world.yaml"/>
  <arg name="robots" default="" doc="robot stacks robot_0 .. robot_(robots-1); empty: every robot of the world. At most the world's robots, robots_file's entries (config/robots.yaml: 3, robot_0 .. robot_2) and 4 (this file)"/>
  <arg name="robots_file" default="$(find mrslam)/config/robots.yaml"/>
  <arg name="real_time_factor" default="1.0"/>
  <arg name="seed" default="0"/>                    <!-- the simulator's and every SLAM node's seed -->
  <arg name="olsrd_plugin" default="txtinfo"/>      <!-- txtinfo | jsoninfo: served by the sim, polled by the robots -->
  <arg name="olsrd_port" default="" doc="olsrd info port; empty: the plugin's default, 2006 txtinfo, 9090 jsoninfo"/>
  <arg name="filter" default="true"/>
  <arg name="slam_overlay" default="$(find mrslam)/config/slam_sim.yaml"/>
  <arg name="team_params" default="$(find mrslam)/config/team.yaml"/>
  <arg name="duration" default="0"/>

  <!-- The robot count, decided while the file is read (an <include if> needs it then): the
       'prefix:' keys of the world's and robots_file's robot lists are counted (comments
       skipped). The sim checks the same against the parsed files (~team_robots) and stops the
       launch if they disagree. A bad count stops roslaunch with "Invalid <arg> tag: ..."
       and the reason. -->
  <arg name="world_robots" value="$(eval sum(l.split('#')[0].replace('{', ' ').replace(',', ' ').split().count('prefix:') for l in open(world)))"/>
  <arg name="table_robots" value="$(eval sum(l.split('#')[0].replace('{', ' ').replace(',', ' ').split().count('prefix:') for l in open(robots_file)))"/>
  <arg name="robots_wanted" value="$(eval world_robots if str(robots) == '' else int(robots))"/>
  <arg name="n_robots" value="$(eval robots_wanted if 1 &lt;= robots_wanted &lt;= min(4, world_robots, table_robots) else dict()['team_sim.launch: robots:=%s cannot be served: world %s has %d robots, robots_file %s lists %d, and this launch file starts at most 4 robot stacks; pass robots:=N with 1 &lt;= N &lt;= %d' % (robots_wanted, world, world_robots, robots_file, table_robots, min(4, world_robots, table_robots))])"/>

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
    <arg name="start_robots" value="$(arg n_robots)"/>
    <arg name="team_robots" value="$(arg n_robots)"/>
    <arg name="team_robots_from_world" value="$(eval str(robots) == '')"/>
  </include>

  <include file="$(find mrslam)/launch/team_robot.launch">
    <arg name="index" value="0"/> <arg name="ip" value="127.0.1.1"/>
    <arg name="robots_file" value="$(arg robots_file)"/> <arg name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
    <arg name="olsrd_port" value="$(arg olsrd_port)"/> <arg name="seed" value="$(arg seed)"/>
    <arg name="filter" value="$(arg filter)"/> <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
  <include if="$(eval n_robots > 1)" file="$(find mrslam)/launch/team_robot.launch">
    <arg name="index" value="1"/> <arg name="ip" value="127.0.1.2"/>
    <arg name="robots_file" value="$(arg robots_file)"/> <arg name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
    <arg name="olsrd_port" value="$(arg olsrd_port)"/> <arg name="seed" value="$(arg seed)"/>
    <arg name="filter" value="$(arg filter)"/> <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
  <include if="$(eval n_robots > 2)" file="$(find mrslam)/launch/team_robot.launch">
    <arg name="index" value="2"/> <arg name="ip" value="127.0.1.3"/>
    <arg name="robots_file" value="$(arg robots_file)"/> <arg name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
    <arg name="olsrd_port" value="$(arg olsrd_port)"/> <arg name="seed" value="$(arg seed)"/>
    <arg name="filter" value="$(arg filter)"/> <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
  <include if="$(eval n_robots > 3)" file="$(find mrslam)/launch/team_robot.launch">
    <arg name="index" value="3"/> <arg name="ip" value="127.0.1.4"/>
    <arg name="robots_file" value="$(arg robots_file)"/> <arg name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
    <arg name="olsrd_port" value="$(arg olsrd_port)"/> <arg name="seed" value="$(arg seed)"/>
    <arg name="filter" value="$(arg filter)"/> <arg name="slam_overlay" value="$(arg slam_overlay)"/>
    <arg name="team_params" value="$(arg team_params)"/>
  </include>
</launch>
