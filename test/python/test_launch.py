"""The launch files as roslaunch reads them: parameters (--dump-params), nodes (--nodes), usage text.

Checks what the user review found: self_ip reaching every node that identifies itself (and the
nodes refusing one the robot table contradicts), the frame arguments of robot.launch, its seed,
the olsrd port following the plugin, team_sim's robot count following the world, team_bag's
player resolving relative bags against the launching directory, and the usage lines of the
launch files matching the real command lines.
"""

import glob
import importlib.util
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
import xmlrpc.client

import pytest
import yaml

from mrslam.olsr.client import info_port

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
_spec = importlib.util.spec_from_file_location("mrslam_tools_private_master", os.path.join(ROOT, "tools", "private_master.py"))
_tools_rosmaster = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_tools_rosmaster)
LAUNCH = os.path.join(ROOT, "launch")
WORLDS = sorted(glob.glob(os.path.join(ROOT, "worlds", "*.world.yaml")))
ROBOTS_YAML = os.path.join(ROOT, "config", "robots.yaml")
ROBOTS_ISR = os.path.join(ROOT, "config", "robots_isr.yaml")

pytestmark = pytest.mark.skipif(
    shutil.which("roslaunch") is None or shutil.which("rosrun") is None
    or subprocess.run(["rospack", "find", "mrslam"], capture_output=True).returncode,
    reason="needs the built workspace (source .ws/devel/setup.bash)")


def _roslaunch(*args, cwd=None, check=True):
    env = dict(os.environ)
    if cwd:
        env["PWD"] = cwd
    p = subprocess.run(["roslaunch"] + list(args), capture_output=True, text=True, timeout=120,
                       stdin=subprocess.DEVNULL, cwd=cwd, env=env)
    if check:
        assert p.returncode == 0, p.stdout + p.stderr
    return p


def params(launch, *args, cwd=None):
    return yaml.safe_load(_roslaunch("--dump-params", os.path.join(LAUNCH, launch), *args, cwd=cwd).stdout)


def _polled_port(p, node):
    """The port node (robot_table, sim or static_radio) uses, from its dumped parameters: each of
    them resolves ~olsrd_port through info_port (empty: the plugin's default)."""
    return info_port(p[node + "/olsrd_plugin"], p.get(node + "/olsrd_port", ""))


def nodes(launch, *args):
    return _roslaunch("--nodes", os.path.join(LAUNCH, launch), *args).stdout.split()


# ------------------------------------------------------------------ robot.launch
def test_robot_launch_default_frames_and_seed():
    p = params("robot.launch", "robot:=robot_1")
    assert p["/robot_1/slam/base_frame"] == "robot_1/base_link"
    assert p["/robot_1/slam/odom_frame"] == "robot_1/odom"
    for node in ("slam", "map_exchange", "filter", "merger"):
        assert p["/robot_1/%s/map_frame" % node] == "robot_1/map"
    assert p["/robot_1/map_exchange/base_frame"] == "robot_1/base_link"
    assert p["/robot_1/merger/global_frame"] == "robot_1/Global_map"
    assert p["/robot_1/slam/seed"] == 0


def test_robot_launch_frame_args_reach_every_node():
    p = params("robot.launch", "robot:=robot_1", "base_frame:=r1/base_footprint", "odom_frame:=r1/odom_combined",
               "map_frame:=r1/slam_map", "global_frame:=r1/team_map")
    assert p["/robot_1/slam/base_frame"] == "r1/base_footprint"
    assert p["/robot_1/map_exchange/base_frame"] == "r1/base_footprint"
    assert p["/robot_1/slam/odom_frame"] == "r1/odom_combined"
    for node in ("slam", "map_exchange", "filter", "merger"):
        assert p["/robot_1/%s/map_frame" % node] == "r1/slam_map", node
    assert p["/robot_1/merger/global_frame"] == "r1/team_map"
    assert not [k for k, v in p.items() if isinstance(v, str) and v.startswith("robot_1/")
                and k.endswith("_frame")]


def test_robot_launch_passes_seed_to_slam():
    assert params("robot.launch", "robot:=robot_0", "seed:=7")["/robot_0/slam/seed"] == 7


def test_robot_launch_self_ip_reaches_every_node_that_finds_itself():
    p = params("robot.launch", "robot:=robot_1", "self_ip:=10.234.100.20", "robots_file:=%s" % ROBOTS_ISR)
    for node in ("robot_table", "map_exchange", "filter", "merger"):
        assert p["/robot_1/%s/self_ip" % node] == "10.234.100.20", node
        assert p["/robot_1/%s/robots_file" % node] == ROBOTS_ISR, node


@pytest.mark.parametrize("args, port", [
    ([], 2006), (["olsrd_plugin:=txtinfo"], 2006), (["olsrd_plugin:=jsoninfo"], 9090),
    (["olsrd_plugin:=jsoninfo", "olsrd_port:=2345"], 2345), (["olsrd_port:=2345"], 2345)])
def test_robot_launch_olsrd_port_follows_the_plugin(args, port):
    p = params("robot.launch", "robot:=robot_0", *args)
    assert _polled_port(p, "/robot_0/robot_table") == port


# ------------------------------------------------------------ team launch files
def test_team_robot_checks_its_address_and_passes_plugin_and_seed():
    p = params("team_robot.launch", "index:=1", "ip:=127.0.1.2", "olsrd_plugin:=jsoninfo", "seed:=3")
    assert p["/robot_1/robot_table/self_ip"] == "127.0.1.2"
    assert p["/robot_1/robot_table/olsrd_host"] == "127.0.1.2"
    assert p["/robot_1/robot_table/olsrd_plugin"] == "jsoninfo"
    assert _polled_port(p, "/robot_1/robot_table") == 9090
    assert p["/robot_1/slam/seed"] == 3


@pytest.mark.parametrize("launch, args, servers", [
    ("sim.launch", [], ["/sim"]),
    ("team_sim.launch", [], ["/sim"]),
    ("team_bag.launch", ["bags:=x.bag"], ["/static_radio"])])
@pytest.mark.parametrize("plugin, port", [("txtinfo", 2006), ("jsoninfo", 9090)])
def test_stand_ins_and_robots_agree_on_plugin_and_port(launch, args, servers, plugin, port):
    p = params(launch, "olsrd_plugin:=%s" % plugin, *args)
    tables = [k[:-len("/olsrd_port")] for k in p if k.endswith("robot_table/olsrd_port")]
    assert len(tables) == (0 if launch == "sim.launch" else 3 if launch == "team_sim.launch" else 2)
    for n in servers + tables:
        assert _polled_port(p, n) == port, n
        assert p[n + "/olsrd_plugin"] == plugin, n
    p = params(launch, "olsrd_plugin:=%s" % plugin, "olsrd_port:=22999", *args)
    assert {_polled_port(p, n) for n in servers + tables} == {22999}


def _world_prefixes(path):
    with open(path) as f:
        return [r["prefix"] for r in yaml.safe_load(f)["robots"]]


@pytest.mark.parametrize("world", WORLDS, ids=os.path.basename)
def test_team_sim_starts_one_stack_per_requested_robot(world):
    want = _world_prefixes(world)
    stacks = sorted({n.split("/")[1] for n in nodes("team_sim.launch", "world:=%s" % world, "robots:=%d" % len(want))
                     if n != "/sim"})
    assert stacks == sorted(want)
    p = params("team_sim.launch", "world:=%s" % world, "robots:=%d" % len(want))
    assert p["/sim/team_robots"] == len(stacks) and p["/sim/start_robots"] == len(stacks)


def test_team_sim_default_is_the_default_worlds_team():
    stacks = {n.split("/")[1] for n in nodes("team_sim.launch") if n != "/sim"}
    assert sorted(stacks) == sorted(_world_prefixes(os.path.join(ROOT, "worlds", "arena2.world.yaml")))


def test_team_sim_fewer_robots_than_the_world_on_request():
    arena2 = os.path.join(ROOT, "worlds", "arena2.world.yaml")
    stacks = {n.split("/")[1] for n in nodes("team_sim.launch", "world:=%s" % arena2, "robots:=2") if n != "/sim"}
    assert stacks == {"robot_0", "robot_1"}


def test_team_sim_hands_the_count_to_the_sim_which_is_required():
    # a count the world cannot serve (arena1 has 2 robots) is the sim's start-up check
    # (mrslam.sim.team_mismatch, test_launch_team_size.py); the sim is required, so its
    # exit stops the launch before a stack runs without a robot
    arena1 = os.path.join(ROOT, "worlds", "arena1.world.yaml")
    assert params("team_sim.launch", "world:=%s" % arena1, "robots:=3")["/sim/team_robots"] == 3
    with open(os.path.join(LAUNCH, "sim.launch")) as f:
        assert re.search(r'<node[^>]*name="sim"[^>]*required="true"', f.read())


def test_team_sim_passes_seed_to_the_robots():
    p = params("team_sim.launch", "seed:=4")
    assert p["/sim/seed"] == 4 and p["/robot_0/slam/seed"] == 4 and p["/robot_2/slam/seed"] == 4


# ------------------------------------------------------------------ team_bag player
def _player(cwd, *args):
    import roslaunch.config
    env_pwd = os.environ.get("PWD")
    os.environ["PWD"] = str(cwd)
    try:
        cfg = roslaunch.config.load_config_default([(os.path.join(LAUNCH, "team_bag.launch"), list(args))],
                                                   None, verbose=False)
    finally:
        if env_pwd is None:
            os.environ.pop("PWD", None)
        else:
            os.environ["PWD"] = env_pwd
    player = [n for n in cfg.nodes if n.name == "player"]
    assert len(player) == 1
    return player[0]


def _run_player(node, *extra):
    exe = shutil.which("bag_player") or os.path.join(ROOT, "scripts", "bag_player")
    cmd = [sys.executable, exe] + shlex.split(node.args) + list(extra)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd="/")


@pytest.mark.parametrize("keep_alive", [False, True])
def test_team_bag_player_resolves_relative_bags_from_the_launch_directory(tmp_path, keep_alive):
    (tmp_path / "sub").mkdir()
    (tmp_path / "a.bag").write_bytes(b"")
    (tmp_path / "sub" / "b.bag").write_bytes(b"")
    node = _player(tmp_path, "bags:=a.bag sub/b.bag %s/sub/b.bag" % tmp_path,
                   "keep_alive:=%s" % str(keep_alive).lower())
    assert node.package == "mrslam" and node.type == "bag_player" and node.required
    p = _run_player(node, "--dry-run")
    assert p.returncode == 0, p.stderr
    cmd = shlex.split(p.stdout)
    assert os.path.basename(cmd[0]) == "play"
    assert cmd[-3:] == [str(tmp_path / "a.bag"), str(tmp_path / "sub" / "b.bag"), str(tmp_path / "sub" / "b.bag")]
    assert "--clock" in cmd and ("--keep-alive" in cmd) == keep_alive
    assert cmd[cmd.index("--rate") + 1] == "1.0" and cmd[cmd.index("--delay") + 1] == "3.0"


def test_team_bag_player_required_follows_player_required(tmp_path):
    assert not _player(tmp_path, "bags:=a.bag", "player_required:=false").required


def test_team_bag_player_names_a_missing_bag_and_where_it_looked(tmp_path):
    (tmp_path / "a.bag").write_bytes(b"")
    p = _run_player(_player(tmp_path, "bags:=a.bag missing.bag"))
    assert p.returncode == 2
    assert "missing.bag" in p.stderr and "looked in %s" % tmp_path in p.stderr
    assert "a.bag" not in p.stderr


def test_bag_player_relative_bag_without_a_directory(tmp_path):
    exe = os.path.join(ROOT, "scripts", "bag_player")
    p = subprocess.run([sys.executable, exe, "--dir", "", "--bags", "a.bag", "--dry-run"], capture_output=True,
                       text=True, timeout=60, cwd=str(tmp_path))
    assert p.returncode == 2 and "launching directory is unknown (--dir is empty" in p.stderr


def test_bag_player_without_dir_takes_relative_bags_in_the_shells_directory(tmp_path):
    exe = os.path.join(ROOT, "scripts", "bag_player")
    (tmp_path / "shell").mkdir()
    (tmp_path / "shell" / "a.bag").write_bytes(b"")
    (tmp_path / "cwd").mkdir()
    run = dict(capture_output=True, text=True, timeout=60, cwd=str(tmp_path / "cwd"))
    # $PWD is the shell's directory; the process may run elsewhere (roslaunch: $ROS_HOME)
    env = dict(os.environ, PWD=str(tmp_path / "shell"))
    p = subprocess.run([sys.executable, exe, "--bags", "a.bag missing.bag", "--dry-run"], env=env, **run)
    assert p.returncode == 2 and "looked in %s" % (tmp_path / "shell") in p.stderr and "a.bag" not in p.stderr
    p = subprocess.run([sys.executable, exe, "--bags", "a.bag", "--dry-run", "--clock"], env=env, **run)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split()[-2:] == ["--clock", str(tmp_path / "shell" / "a.bag")]
    env.pop("PWD")           # no $PWD: the current directory
    p = subprocess.run([sys.executable, exe, "--bags", "a.bag", "--dry-run"], env=env, **run)
    assert p.returncode == 2 and "looked in %s" % (tmp_path / "cwd") in p.stderr


def test_bag_player_relative_dir_is_the_launching_shells_not_ros_home(tmp_path):
    # the node runs in $ROS_HOME; bag_dir:=data means $PWD/data
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "a.bag").write_bytes(b"")
    exe = os.path.join(ROOT, "scripts", "bag_player")
    env = dict(os.environ, PWD=str(tmp_path))
    p = subprocess.run([sys.executable, exe, "--dir", "data", "--bags", "a.bag", "--dry-run"], capture_output=True,
                       text=True, timeout=60, cwd="/", env=env)
    assert p.returncode == 0, p.stderr
    assert shlex.split(p.stdout)[-1] == str(tmp_path / "data" / "a.bag")


def test_bag_player_passes_rosbag_options_it_shares_a_prefix_with(tmp_path):
    # rosbag play's own --d(elay) and --bags must reach rosbag, not be taken as abbreviations
    (tmp_path / "a.bag").write_bytes(b"")
    exe = os.path.join(ROOT, "scripts", "bag_player")
    p = subprocess.run([sys.executable, exe, "--dir", str(tmp_path), "--bags", "a.bag", "--dry-run", "--d", "3"],
                       capture_output=True, text=True, timeout=60, cwd="/")
    assert p.returncode == 0, p.stderr
    cmd = shlex.split(p.stdout)
    assert cmd[1:3] == ["--d", "3"] and cmd[-1] == str(tmp_path / "a.bag")


# ---------------------------------------------------------------- usage comments
def _usage_lines():
    """(launch file, text) of every comment and arg doc line that shows a rosrun/roslaunch command."""
    out = []
    for f in sorted(glob.glob(os.path.join(LAUNCH, "*.launch"))):
        text = open(f).read()
        chunks = re.findall(r"<!--(.*?)-->", text, re.S)
        chunks += [a.get("doc", "") for a in ET.parse(f).getroot().iter("arg")]
        for chunk in chunks:
            for line in chunk.splitlines():
                if re.search(r"\b(rosrun|roslaunch) mrslam \S", line):
                    out.append((os.path.basename(f), line.strip()))
    return out


def _help(tool, cache={}):
    if tool not in cache:
        p = subprocess.run(["rosrun", "mrslam", tool, "--help"], capture_output=True, text=True, timeout=60,
                           stdin=subprocess.DEVNULL)
        cache[tool] = p.stdout if p.returncode == 0 and "usage" in p.stdout.lower() else None
    return cache[tool]


def _declared_args(launch):
    return {a.get("name") for a in ET.parse(os.path.join(LAUNCH, launch)).getroot().iter("arg")}


def test_usage_lines_exist():
    files = {f for f, _ in _usage_lines()}
    assert {"robot.launch", "team_bag.launch", "team_sim.launch", "sim.launch"} <= files


@pytest.mark.parametrize("where, line", _usage_lines())
def test_usage_lines_match_the_real_command_lines(where, line):
    for m in re.finditer(r"rosrun mrslam (\S+)((?: \S+)*)", line):
        tool, rest = m.group(1), m.group(2).split()
        helptext = _help(tool)
        assert helptext, "%s: rosrun mrslam %s --help fails" % (where, tool)
        for tok in rest:
            tok = tok.strip("[]()")
            if re.match(r"^-[A-Za-z]{2,}", tok):
                pytest.fail("%s: %r is not an option of %s (long options take two dashes)" % (where, tok, tool))
            if tok.startswith("--"):
                assert re.search(r"(^|[\s\[,])%s\b" % re.escape(tok.split("=")[0]), helptext), \
                    "%s: %s has no option %s" % (where, tool, tok)
    for m in re.finditer(r"roslaunch mrslam (\S+\.launch)((?: \S+)*)", line):
        declared = _declared_args(m.group(1))
        for tok in m.group(2).split():
            if ":=" in tok:
                name = tok.strip("[]").split(":=")[0]
                assert name in declared, "%s: %s has no arg %s" % (where, m.group(1), name)


# ----------------------------------------------------- nodes refusing a wrong self_ip
@pytest.fixture(scope="module")
def master(tmp_path_factory):
    if shutil.which("rosmaster") is None:
        pytest.skip("needs rosmaster")
    port = _tools_rosmaster.free_port()
    uri = "http://127.0.0.1:%d" % port
    home = tmp_path_factory.mktemp("ros_home")
    env = dict(os.environ, ROS_MASTER_URI=uri, ROS_HOME=str(home), ROS_IP="127.0.0.1")
    env.pop("ROS_HOSTNAME", None)
    proc = subprocess.Popen(["rosmaster", "--core", "-p", str(port)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env, start_new_session=True)
    deadline = time.monotonic() + 60
    while True:
        try:
            xmlrpc.client.ServerProxy(uri).getPid("/test")
            break
        except OSError:
            if time.monotonic() > deadline or proc.poll() is not None:
                proc.kill()
                pytest.fail("rosmaster did not come up")
            time.sleep(0.2)
    yield env
    proc.terminate()
    try:
        proc.wait(10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


@pytest.mark.parametrize("script, name", [("robot_table", "robot_table"), ("map_exchange", "map_exchange"),
                                          ("mutual_filter", "filter")])
@pytest.mark.parametrize("self_ip, expect", [
    ("10.234.100.20", ["self_ip 10.234.100.20 disagrees", "robot_1 the ip 127.0.1.2", ROBOTS_YAML]),
    ("127.0.1.3", ["self_ip 127.0.1.3 disagrees", "robot_1 the ip 127.0.1.2", "127.0.1.3 to robot_2"])])
def test_nodes_refuse_a_self_ip_the_table_contradicts(master, script, name, self_ip, expect):
    p = _run_node(master, script, ["__ns:=/robot_1", "__name:=%s" % name, "_robots_file:=%s" % ROBOTS_YAML,
                                   "_self_prefix:=robot_1", "_self_ip:=%s" % self_ip])
    out = p.stdout + p.stderr
    assert p.returncode != 0, out
    for s in expect:
        assert s in out, out


@pytest.mark.parametrize("script, name", [("robot_table", "robot_table"), ("map_exchange", "map_exchange"),
                                          ("mutual_filter", "filter"), ("map_merger", "merger"),
                                          ("static_radio", "static_radio")])
def test_nodes_without_a_robots_file_say_so_in_one_fatal_line(master, script, name):
    # a namespace of its own: the master keeps the private parameters earlier tests set
    p = _run_node(master, script, ["__ns:=/no_table", "__name:=%s" % name, "_self_prefix:=robot_1"])
    out = p.stdout + p.stderr
    assert p.returncode != 0, out
    assert "%s: no ~robots_file parameter" % name in out, out
    assert "Traceback" not in out and "KeyError" not in out, out
    assert len([line for line in out.splitlines() if "[FATAL]" in line]) == 1, out


def _run_node(master, script, args):
    """Run a node script of the devel space (its mrslam has mrslam.msg; src/'s has not) to its end."""
    exe = shutil.which(script) or os.path.join(ROOT, "scripts", script)
    env = dict(master)
    src = os.path.realpath(os.path.join(ROOT, "src"))
    devel = [os.path.join(prefix, "lib", "python3", "dist-packages")
             for prefix in os.environ.get("CMAKE_PREFIX_PATH", "").split(os.pathsep) if prefix]
    devel = [d for d in devel if os.path.isdir(os.path.join(d, "mrslam"))]
    env["PYTHONPATH"] = os.pathsep.join(devel + [p for p in env.get("PYTHONPATH", "").split(os.pathsep)
                                                 if p and os.path.realpath(p) != src and p not in devel])
    return subprocess.run([sys.executable, exe] + args, capture_output=True, text=True, timeout=90, env=env,
                          stdin=subprocess.DEVNULL)
