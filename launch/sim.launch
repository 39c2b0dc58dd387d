<!-- The multi-robot simulator alone: world, sim clock, olsrd stand-ins.
     roslaunch mrslam sim.launch world:=$(rospack find mrslam)/worlds/arena1.world.yaml -->
<launch>
  <arg name="world" default="$(find mrslam)/worlds/arena2.world.yaml" doc="world YAML of worlds/ (arena1, arena2, meet3, far_start)"/>
  <arg name="robots_file" default="$(find mrslam)/config/robots.yaml" doc="robot table YAML (prefix, address, radius of every robot); the default lists robot_0 .. robot_2 on loopback 127.0.1.x"/>
  <arg name="real_time_factor" default="1.0" doc="sim speed against wall time; 0: as fast as possible"/>
  <arg name="seed" default="0" doc="the simulator's random seed"/>
  <arg name="olsrd" default="true" doc="true: olsrd stand-ins answer at every robot's address"/>
  <arg name="olsrd_plugin" default="txtinfo" doc="txtinfo or jsoninfo: how the stand-ins answer"/>
  <arg name="olsrd_port" default="" doc="(optional) olsrd info port; empty: the plugin's default, 2006 txtinfo, 9090 jsoninfo"/>
  <arg name="duration" default="0" doc="sim seconds to run, then stop; 0: until killed"/>
  <arg name="start_after_topic" default="" doc="(optional) hold the robots at their starts until this topic, per robot ({prefix}), has a message, e.g. /{prefix}/map_metadata; empty: start at once"/>
  <arg name="start_robots" default="0" doc="wait for the first N robots only; 0: all"/>
  <arg name="team_robots" default="0" doc="robot stacks robot_0 .. robot_(N-1) started beside the sim: it fails at start-up if the world or robots_file lacks one; 0: no check"/>

  <param name="/use_sim_time" value="true"/>
  <node pkg="mrslam" type="sim" name="sim" output="screen" required="true">
    <param name="world" value="$(arg world)"/>
    <param name="robots_file" value="$(arg robots_file)"/>
    <param name="real_time_factor" value="$(arg real_time_factor)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="olsrd" value="$(arg olsrd)"/>
    <param name="olsrd_plugin" value="$(arg olsrd_plugin)"/>
    <param name="olsrd_port" value="$(arg olsrd_port)"/>
    <param name="duration" value="$(arg duration)"/>
    <param name="start_after_topic" value="$(arg start_after_topic)"/>
    <param name="start_robots" value="$(arg start_robots)"/>
    <param name="team_robots" value="$(arg team_robots)"/>
  </node>
</launch>
