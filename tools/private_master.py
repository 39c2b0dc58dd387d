"""A private ROS master for the tools and benches that run a whole team (tools/demo.py, bench/team_bag)."""

import os
import signal
import socket
import subprocess
import sys
import time


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def start_master(log, prog, attempts=5):
    """roscore on a free port (another port if that one was taken meanwhile): (process, env).

    Also sets ROS_MASTER_URI in this process's environment; exits with a ``prog:`` message if no
    attempt comes up.
    """
    import rosgraph
    for _ in range(attempts):
        port = free_port()
        env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:%d" % port)
        proc = subprocess.Popen(["roscore", "-p", str(port)], stdout=log, stderr=subprocess.STDOUT,
                                env=env, start_new_session=True)
        t0 = time.monotonic()
        while proc.poll() is None and time.monotonic() - t0 < 60:
            if rosgraph.is_master_online(env["ROS_MASTER_URI"]):
                os.environ["ROS_MASTER_URI"] = env["ROS_MASTER_URI"]
                return proc, env
            time.sleep(0.2)
        stop(proc)
    sys.exit("%s: roscore did not come up (%d attempts; see the log)" % (prog, attempts))


def stop(*procs):
    """SIGINT to each process group, then SIGKILL to any still there after 20 s."""
    for p in procs:
        if p is not None and p.poll() is None:
            os.killpg(p.pid, signal.SIGINT)
    for p in procs:
        if p is not None:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
