"""ROS-free multi-robot 2D simulator (a small Stage replacement).

Public API:

* ``load_world(path) -> World``, ``parse_world(doc, path, grid)``, ``WorldError``
  (world YAML format: ``mrslam.sim.world`` docstring and ``worlds/README.md``);
* ``team_mismatch(world, count, table_prefixes, table_source)``: why the robot
  stacks robot_0 .. robot_(count-1) of team_sim.launch do not fit the world (or None);
* ``Simulator(world, seed=0, start_time=0.0, dt=0.01)`` with ``step()``,
  ``run()``, ``set_cmd_vel()``, ``resume_route()``, ``release()``, ``holding()``, ``scan()``, ``odometry()``,
  ``robot_poses()``, ``true_pose()``, ``ground_truth()``, ``laser_pose()``,
  ``odom_origin()``, ``mission_done()``;
  samples are ``LaserScan`` and ``Odometry`` dataclasses
  (``mrslam.sim.simulator`` docstring);
* ``GridRayCaster`` (``cast``, ``circle_free``, ``walls_between``,
  ``line_of_sight``), ``ray_circles``, ``ray_circles_uniform``
  (``mrslam.sim.raycast``).

``mrslam.sim.bag_export`` writes a mission to per-robot ROS bags without a ROS
graph (deterministic input for ``slam_offline``; needs rosbag).

The radio model (``mrslam.sim.radio``) can use ``sim.world.grid``,
``sim.robot_poses()`` and ``sim.world.caster.walls_between(x0, y0, x1, y1)``
(number of obstacles a straight path enters, for multi-wall path loss).
"""

from mrslam.sim.raycast import GridRayCaster, ray_circles, ray_circles_uniform
from mrslam.sim.simulator import CMD_VEL_TIMEOUT, LaserScan, Odometry, Simulator
from mrslam.sim.world import (LaserSpec, OdomSpec, RobotSpec, Waypoint, World, WorldError, load_world,
                              parse_world, team_mismatch)

__all__ = ["GridRayCaster", "ray_circles", "ray_circles_uniform", "Simulator", "LaserScan", "Odometry",
           "CMD_VEL_TIMEOUT",
           "World", "WorldError", "RobotSpec", "LaserSpec", "OdomSpec", "Waypoint", "load_world",
           "parse_world", "team_mismatch"]
