"""Running test code as mrslam's nodes run: with the catkin devel space (mrslam.msg) first."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", ".."))
DEVEL = os.path.join(ROOT, ".ws", "devel", "lib", "python3", "dist-packages")


def run_with_devel(code, timeout=120):
    """Run the Python source `code` in a subprocess with the devel space's mrslam package (with
    mrslam.msg) before src/; skips the test without a devel space or rospy. Returns the
    CompletedProcess (text stdout and stderr)."""
    if not os.path.isdir(os.path.join(DEVEL, "mrslam", "msg")):
        pytest.skip("no catkin devel space with mrslam.msg (make build)")
    pytest.importorskip("rospy")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([DEVEL, os.path.join(ROOT, "src"),
                                                       os.environ.get("PYTHONPATH", "")]))
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          timeout=timeout)
