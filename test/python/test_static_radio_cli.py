"""static_radio's command line: --help without a ROS master, unknown --options refused, ROS
arguments left to rospy (mrslam.nodes.static_radio)."""
import os
import subprocess
import sys

import pytest

from mrslam.nodes import static_radio

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")


class _Reached(Exception):
    pass


@pytest.fixture
def no_master(monkeypatch):
    """rospy.init_node raises _Reached: a call that gets that far would have talked to a master."""
    def init_node(*a, **kw):
        raise _Reached(a)
    monkeypatch.setattr(static_radio.rospy, "init_node", init_node)


@pytest.mark.parametrize("flag", ["--help", "-h"])
def test_help_prints_usage_and_parameters_without_ros(no_master, capsys, flag):
    with pytest.raises(SystemExit) as e:
        static_radio.main(["static_radio", flag])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: rosrun mrslam static_radio")
    assert "olsrd txtinfo/jsoninfo stand-in" in out and "every robot of a robot table" in out
    for param, default in [("~robots_file", "required"), ("~count", "default 0: all"),
                           ("~link_quality", "default 1.0"), ("~olsrd_plugin", "txtinfo (default)"),
                           ("~olsrd_port", "2006 for txtinfo, 9090 for jsoninfo")]:
        line = out[out.index("  " + param):]
        assert default in line[:200], (param, line[:200])


def test_unknown_option_is_one_line_exit_2(no_master, capsys):
    with pytest.raises(SystemExit) as e:
        static_radio.main(["static_radio", "--robots-file", "x.yaml"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err == ("static_radio: unknown option --robots-file (it takes ROS parameters such as "
                   "_robots_file:=FILE; see static_radio --help)\n")


def test_ros_arguments_go_on_to_rospy(no_master):
    # what roslaunch and rosrun pass: node name, log file, private parameters, remappings
    with pytest.raises(_Reached):
        static_radio.main(["static_radio", "__name:=radio", "__log:=/tmp/x.log", "_count:=2",
                           "_robots_file:=/tmp/robots.yaml", "chatter:=/other"])
    with pytest.raises(_Reached):
        static_radio.main(["static_radio"])


def test_help_as_a_process_exits_at_once_with_an_unreachable_master():
    env = dict(os.environ, ROS_MASTER_URI="http://127.0.0.1:9",
               PYTHONPATH=os.pathsep.join([os.path.join(ROOT, "src"), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "static_radio"), "--help"],
                       capture_output=True, text=True, timeout=20, env=env, stdin=subprocess.DEVNULL)
    assert p.returncode == 0 and "usage: rosrun mrslam static_radio" in p.stdout, p.stderr
    assert "~link_quality" in p.stdout and not p.stderr
