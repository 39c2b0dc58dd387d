<!-- rviz for one robot: partial map, global map, teammates' poses, laser raw and
     filtered, tf tree.  roslaunch mrslam rviz.launch robot:=robot_1
     The saved config (rviz/robot.rviz) is written for robot_0; for another robot its
     topic and frame names are rewritten on the fly. -->
<launch>
  <arg name="robot" default="robot_0" doc="the robot whose maps, lasers and teammates are shown"/>
  <arg name="config" default="$(find mrslam)/rviz/robot.rviz" doc="rviz config written for robot_0 (renamed for robot on the fly)"/>
  <node pkg="mrslam" type="rviz_for_robot" name="rviz_$(arg robot)" output="screen"
        args="$(arg config) $(arg robot)"/>
</launch>
