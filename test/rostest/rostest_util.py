"""Shared helpers of the rostest clients in this folder (imported from beside them)."""

import time

import rospy


def wait_for(cond, wall_timeout, what):
    """Wait until cond() is true, polling; fail the test after wall_timeout seconds of wall time."""
    t0 = time.monotonic()
    while not cond():
        if rospy.is_shutdown() or time.monotonic() - t0 > wall_timeout:
            raise AssertionError("timed out after %.0f s waiting for %s" % (wall_timeout, what))
        time.sleep(0.05)
