"""`rosrun mrslam <tool>` resolves each executable once in the built workspace (make test env)."""
import shutil
import subprocess

import pytest

pytestmark = pytest.mark.skipif(
    shutil.which("rosrun") is None or subprocess.run(["rospack", "find", "mrslam"], capture_output=True).returncode,
    reason="needs the built workspace (source .ws/devel/setup.bash)")


@pytest.mark.parametrize("tool", ["align_maps", "merge_maps", "carmen_to_bag", "evaluate_relations", "plot_slam_run",
                                  "map_saver", "map_server", "rviz_for_robot"])
def test_rosrun_finds_the_tool_once(tool):
    p = subprocess.run(["rosrun", "mrslam", tool, "--help"], capture_output=True, text=True, timeout=60,
                       stdin=subprocess.DEVNULL)
    assert "non-unique executable" not in p.stdout + p.stderr
    assert p.returncode == 0 and "usage" in p.stdout.lower()


def test_rosrun_cpp_tool():
    p = subprocess.run(["rosrun", "mrslam", "slam_offline"], capture_output=True, text=True, timeout=60,
                       stdin=subprocess.DEVNULL)
    assert "usage: slam_offline" in p.stdout + p.stderr
