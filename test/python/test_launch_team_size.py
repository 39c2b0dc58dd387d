"""mrslam.sim.team_mismatch: the sim's start-up check of team_sim.launch's robot stacks (ROS-free)."""
import os

from mrslam import sim, team

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ARENA1 = os.path.join(ROOT, "worlds", "arena1.world.yaml")      # robot_0, robot_1
ARENA2 = os.path.join(ROOT, "worlds", "arena2.world.yaml")      # robot_0 .. robot_2
TABLE = [e.prefix for e in team.load_robot_table(os.path.join(ROOT, "config", "robots.yaml"))]


def test_stacks_that_the_world_and_table_serve_pass():
    w = sim.load_world(ARENA2)
    for n in (0, 1, 2, 3):
        assert sim.team_mismatch(w, n, TABLE, "config/robots.yaml") is None


def test_a_stack_without_a_simulated_robot_is_named():
    why = sim.team_mismatch(sim.load_world(ARENA1), 3, TABLE)
    assert why and "robot_2 would have no simulated robot" in why
    assert "arena1.world.yaml has 2 robots (robot_0, robot_1)" in why and "robots:=2 or fewer" in why


def test_a_stack_without_a_table_entry_is_named():
    why = sim.team_mismatch(sim.load_world(ARENA2), 3, ["robot_0", "robot_1"], "two.yaml")
    assert why and "two.yaml lists only robot_0, robot_1" in why and "robot_2 would have no address" in why
