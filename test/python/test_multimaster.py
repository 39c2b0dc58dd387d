"""Three roscores on loopback (issue 4): one master per robot, maps cross between masters.

Each robot k has its own loopback address 127.0.1.(k+1), its own roscore on a
free port there, and runs robot_table (polling an olsrd txtinfo stand-in on
its address, served from this test process with full-quality links to every
teammate), map_exchange in ``~mode:=multi`` (TCP transport bound to the
robot's address) and a synthetic evolving map (test/rostest/team_fake_map.py).
The test checks that maps cross between the masters, that killing robot_2's
master and nodes (SIGKILL, like a crash or a power cut) leaves robot_0 and
robot_1 exchanging and logging the failed transfers, and that a restarted
robot_2 is picked up again in both directions. Then robot_2's SLAM stand-in
alone restarts (a new map frame, which the teammates follow), its map_exchange
alone restarts (the same map frame: nothing dropped), and both restart (a new
map frame again). robot_1's stand-in also offers
the map of robot_3 (in the table, never started) as placed, which must reach
the other two relayed over TCP, and robot_0 as placed by itself, which robot_0 must
be told of in a placement packet. Everything runs on wall time,
is bounded by timeouts and is killed at the end.
"""

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import xmlrpc.client

import pytest
import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROBOTS = ["robot_0", "robot_1", "robot_2"]
IPS = {p: "127.0.1.%d" % (i + 1) for i, p in enumerate(ROBOTS)}
OLSRD_PORT = 22206
TRANSPORT_PORT = 22411
EXCHANGE_TIMEOUT = 4.0
ROBOTS_FILE = os.path.join(ROOT, "test", "worlds", "team_robots.yaml")
SCRIPTS = os.path.join(ROOT, "scripts")

pytestmark = pytest.mark.skipif(shutil.which("roscore") is None or
                                not os.environ.get("ROS_PACKAGE_PATH"),
                                reason="needs ROS (source .ws/devel/setup.bash)")

LINE = re.compile(r"\[(INFO|WARN|ERROR)\] \[([0-9.]+)\]: (.*)")


def _free_port(ip):
    s = socket.socket()
    s.bind((ip, 0))
    port = s.getsockname()[1]
    s.close()
    return port


def _full_links_state(me):
    from mrslam.olsr import LinkState, NeighborState, NodeState
    others = [IPS[p] for p in ROBOTS if IPS[p] != me]
    return NodeState(main_ip=me, links=[LinkState(ip, 255, 255) for ip in others],
                     neighbors=[NeighborState(ip, True) for ip in others])


class Robot:
    """One robot: its roscore and its three nodes, each in its own process group."""

    def __init__(self, prefix, logdir):
        self.prefix, self.ip = prefix, IPS[prefix]
        self.logdir = logdir
        self.procs = []
        self.starts = 0

    def env(self):
        env = dict(os.environ)
        env["ROS_MASTER_URI"] = self.uri
        env["ROS_IP"] = self.ip
        env.pop("ROS_HOSTNAME", None)
        env["ROS_HOME"] = os.path.join(self.logdir, "%s.home" % self.prefix)
        env["PYTHONUNBUFFERED"] = "1"
        # the nodes need the devel space's mrslam package (with mrslam.msg) first, not src/
        src = os.path.join(ROOT, "src")
        env["PYTHONPATH"] = os.pathsep.join(
            p for p in env.get("PYTHONPATH", "").split(os.pathsep)
            if p and os.path.realpath(p) != os.path.realpath(src))
        return env

    def _spawn(self, name, cmd):
        # appended to: a node restarted alone under the same master goes on in the same log
        log = open(os.path.join(self.logdir, "%s.%s.%d.log" % (self.prefix, name, self.starts)), "a")
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=self.env(),
                             start_new_session=True, cwd=self.logdir)
        log.close()
        self.procs.append(p)
        return p

    def start(self):
        self.start_master()
        self.start_nodes()

    def start_master(self):
        self.starts += 1
        self.port = _free_port(self.ip)
        self.uri = "http://%s:%d" % (self.ip, self.port)
        self._spawn("roscore", ["roscore", "-p", str(self.port)])

    def start_nodes(self):
        deadline = time.monotonic() + 90
        while True:
            try:
                xmlrpc.client.ServerProxy(self.uri).getPid("/test")
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise AssertionError("roscore of %s did not come up" % self.prefix)
                time.sleep(0.3)
        py = sys.executable
        common = ["__ns:=/%s" % self.prefix, "_robots_file:=%s" % ROBOTS_FILE,
                  "_self_prefix:=%s" % self.prefix]
        self._spawn("robot_table", [py, os.path.join(SCRIPTS, "robot_table"), "__name:=robot_table",
                                    "_olsrd_host:=%s" % self.ip, "_olsrd_port:=%d" % OLSRD_PORT,
                                    "_poll_rate:=2.0", "_hold_time:=5.0"] + common)
        self.exchange = self._spawn("map_exchange", [py, os.path.join(SCRIPTS, "map_exchange"),
                                     "__name:=map_exchange", "_mode:=multi",
                                     "_transport_port:=%d" % TRANSPORT_PORT,
                                     "_exchange_timeout:=%.1f" % EXCHANGE_TIMEOUT,
                                     "_transfer_timeout:=2.0"] + common)
        self.start_slam(ROBOTS.index(self.prefix) + 10 * self.starts)
        self.t_start = time.time()

    def start_slam(self, seed):
        """The SLAM node's stand-in (its map, begun anew at every start, from `seed`)."""
        self.slam = self._spawn(
            "fake_map", [sys.executable, os.path.join(ROOT, "test", "rostest", "team_fake_map.py"),
                         "__ns:=/%s" % self.prefix, "__name:=fake_map", "_prefix:=%s" % self.prefix,
                         "_period:=1.0", "_base_tf:=true", "_seed:=%d" % seed]
            + (['_relay_after:=0.001', '_relay:=[[robot_3, ""], [robot_0, ""]]'] if self.prefix == "robot_1"
               else []))

    def restart_slam(self, seed):
        """Kill the SLAM stand-in alone (its process group) and start it again: a new map."""
        os.killpg(self.slam.pid, signal.SIGKILL)
        self.slam.wait(10)
        self.procs.remove(self.slam)
        self.start_slam(seed)

    def stop_exchange(self):
        """Kill map_exchange alone (its process group), like a crash."""
        os.killpg(self.exchange.pid, signal.SIGKILL)
        self.exchange.wait(10)
        self.procs.remove(self.exchange)

    def start_exchange(self):
        """Start map_exchange again, with the arguments of its last start."""
        self.exchange = self._spawn("map_exchange", self.exchange.args)

    def kill(self):
        """SIGKILL every process of this robot, master included, then reap.

        roscore (roslaunch) starts rosmaster and rosout in sessions of their own, so
        killing its process group is not enough: the whole process tree is killed.
        """
        self.signal(signal.SIGKILL)
        for p in self.procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                pass
        self.procs = []

    def _tree(self):
        """pids of our processes and all their descendants (from /proc)."""
        children = {}
        for d in os.listdir("/proc"):
            if d.isdigit():
                try:
                    with open("/proc/%s/stat" % d) as f:
                        ppid = int(f.read().rsplit(")", 1)[1].split()[1])
                except (OSError, ValueError, IndexError):
                    continue
                children.setdefault(ppid, []).append(int(d))
        out, todo = [], [p.pid for p in self.procs if p.poll() is None]
        while todo:
            pid = todo.pop()
            out.append(pid)
            todo.extend(children.get(pid, []))
        return out

    def signal(self, sig):
        """Send `sig` to every process of this robot (whole trees, see kill)."""
        for pid in self._tree():
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass

    def stats(self):
        """The latched ~stats JSON of this robot's map_exchange, read from its own master."""
        out = subprocess.run(["rostopic", "echo", "-n", "1", "/%s/map_exchange/stats" % self.prefix],
                             env=self.env(), capture_output=True, text=True, timeout=30).stdout
        return json.loads(yaml.safe_load(out.split("---")[0])["data"])

    def alive(self):
        return bool(self.procs) and all(p.poll() is None for p in self.procs)

    def lines(self, node):
        """[(wall time, level, text)] of every run of `node` so far."""
        out = []
        for k in range(1, self.starts + 1):
            path = os.path.join(self.logdir, "%s.%s.%d.log" % (self.prefix, node, k))
            try:
                with open(path, errors="replace") as f:
                    for ln in f:
                        m = LINE.search(ln)
                        if m:
                            out.append((float(m.group(2)), m.group(1), m.group(3)))
            except OSError:
                pass
        return out

    def received(self, sender, since=0.0):
        """[(wall time, seq, crc)] of maps received from `sender` after `since`."""
        pat = re.compile(r"received map seq (\d+) from \[%s\] \(\d+x\d+ crc (0x[0-9a-f]+)" % sender)
        return [(t, int(m.group(1)), m.group(2)) for t, _, txt in self.lines("map_exchange")
                if t >= since for m in [pat.search(txt)] if m]

    def sent(self, receiver, since=0.0):
        """{crc} of exchanges to `receiver` after `since`."""
        pat = re.compile(r"exchange #\d+ -> \[%s\] seq (\d+) stamp [0-9.]+: \w+ map of \[%s\] "
                         r"\d+x\d+ crc (0x[0-9a-f]+)" % (receiver, self.prefix))
        return {m.group(2) for t, _, txt in self.lines("map_exchange") if t >= since
                for m in [pat.search(txt)] if m}

    def failures(self, receiver, since=0.0):
        return [txt for t, lvl, txt in self.lines("map_exchange") if t >= since and lvl == "WARN"
                and ("to [%s]" % receiver) in txt and "failed" in txt]

    def published(self, topic):
        """Node names publishing `topic` on this robot's master."""
        code, _, state = xmlrpc.client.ServerProxy(self.uri).getSystemState("/test")
        for t, nodes in state[0]:
            if t == topic:
                return nodes
        return []


def wait_until(cond, timeout, what, robots):
    deadline = time.monotonic() + timeout
    while not cond():
        for r in robots:
            if r.procs and not r.alive():
                raise AssertionError("a process of %s died while waiting for %s" % (r.prefix, what))
        if time.monotonic() > deadline:
            raise AssertionError("timed out after %.0f s waiting for %s" % (timeout, what))
        time.sleep(0.5)


def _start_standins():
    """olsrd txtinfo stand-ins for the three robots (retrying a port still held for a moment)."""
    from mrslam.olsr import OlsrStandinServer
    deadline = time.monotonic() + 20
    while True:
        servers = []
        try:
            for p in ROBOTS:
                servers.append(OlsrStandinServer(IPS[p], OLSRD_PORT,
                                                 (lambda me=IPS[p]: _full_links_state(me))).start())
            return servers
        except OSError:
            for s in servers:
                s.stop()
            if time.monotonic() > deadline:
                raise
            time.sleep(0.5)


@pytest.fixture
def team(tmp_path):
    servers = _start_standins()
    robots = {p: Robot(p, str(tmp_path)) for p in ROBOTS}
    try:
        yield robots
    finally:
        for r in robots.values():
            r.kill()
        for s in servers:
            s.stop()


def _got_from_all(robots, since):
    return all(len(robots[r].received(s, since)) >= 2 for r in ROBOTS for s in ROBOTS if r != s)


def test_three_masters_exchange_survive_a_killed_master_and_pick_it_up_again(team):
    t_begin = time.monotonic()
    for r in team.values():
        r.start_master()          # the three masters start in parallel
    for r in team.values():
        r.start_nodes()
    rlist = list(team.values())
    # 1. maps cross between the three masters, in both directions of every pair
    wait_until(lambda: _got_from_all(team, 0.0), 120, "maps between all three masters", rlist)
    for r in ROBOTS:
        for s in ROBOTS:
            if r == s:
                continue
            got = team[r].received(s)
            assert {crc for _, _, crc in got} <= team[s].sent(r), \
                "%s rebuilt a map %s never sent it" % (r, s)
            assert team[r].published("/%s/%s/map" % (r, s)) == ["/%s/map_exchange" % r]
    for r in ("robot_0", "robot_2"):     # robot_1 relays robot_3's map over TCP
        wait_until(lambda: any("received the map of [robot_3] relayed by [robot_1]" in txt
                               for _, _, txt in team[r].lines("map_exchange")), 30,
                   "robot_3's map relayed to %s" % r, rlist)
        assert team[r].published("/%s/robot_1/maps" % r) == ["/%s/map_exchange" % r]
    # robot_1 "placed" robot_0 itself: it tells robot_0 where, in a placement packet over TCP
    wait_until(lambda: any("[robot_1] places my map frame at" in txt
                           for _, _, txt in team["robot_0"].lines("map_exchange")), 30,
               "robot_1's placement of robot_0 over TCP", rlist)
    assert not any("places my map frame" in txt for _, _, txt in team["robot_2"].lines("map_exchange"))
    # 2. robot_2 freezes (every process stopped: connections are accepted, nothing answers),
    #    so transfers to it time out; robot_0 and robot_1 carry on at their usual pace
    team["robot_2"].signal(signal.SIGSTOP)
    t_stop = time.time()
    try:
        wait_until(lambda: (len(team["robot_0"].received("robot_1", t_stop)) >= 2
                            and len(team["robot_1"].received("robot_0", t_stop)) >= 2
                            and any("timed out" in f for f in team["robot_0"].failures("robot_2", t_stop))),
                   40, "exchanges while robot_2 is frozen", [team["robot_0"], team["robot_1"]])
        got = [t for t, _, _ in team["robot_0"].received("robot_1", t_stop)]
        assert got[0] - t_stop < 2 * EXCHANGE_TIMEOUT + 2, "robot_0 stalled behind the frozen robot_2"
    finally:
        team["robot_2"].signal(signal.SIGCONT)
    # 3. robot_2's master and nodes die mid-mission
    team["robot_2"].kill()
    t_kill = time.time()

    def survivors_go_on():
        return (len(team["robot_0"].received("robot_1", t_kill)) >= 2
                and len(team["robot_1"].received("robot_0", t_kill)) >= 2
                and team["robot_0"].failures("robot_2", t_kill)
                and team["robot_1"].failures("robot_2", t_kill))
    wait_until(survivors_go_on, 60, "robot_0 and robot_1 exchanging without robot_2",
               [team["robot_0"], team["robot_1"]])
    assert team["robot_0"].alive() and team["robot_1"].alive()
    for r in ("robot_0", "robot_1"):
        errors = [txt for t, lvl, txt in team[r].lines("map_exchange") if lvl == "ERROR"]
        assert errors == [], errors
        assert team[r].published("/%s/robot_1/map" % r if r == "robot_0" else "/robot_1/robot_0/map")
    # 4. robot_2 comes back with a new master: picked up again in both directions
    team["robot_2"].start()
    t_back = team["robot_2"].t_start

    def back_in():
        return all(team[r].received(s, t_back) for r, s in
                   (("robot_0", "robot_2"), ("robot_1", "robot_2"),
                    ("robot_2", "robot_0"), ("robot_2", "robot_1")))
    wait_until(back_in, 90, "the restarted robot_2 exchanging again", rlist)
    for r in ("robot_0", "robot_1"):
        assert any("[robot_2] restarted" in txt for t, _, txt in team[r].lines("map_exchange")
                   if t >= t_back)
        # its new run is a new map frame (a newer epoch): what it relayed before is dropped
        assert any("[robot_2] began a new map frame" in txt
                   for t, _, txt in team[r].lines("map_exchange") if t >= t_back)
    for r, s in (("robot_0", "robot_2"), ("robot_1", "robot_2"), ("robot_2", "robot_0")):
        assert {crc for _, _, crc in team[r].received(s, t_back)} <= team[s].sent(r, t_back - 5)
    assert all(r.alive() for r in rlist)
    st = team["robot_0"].stats()
    assert st["mates"]["robot_1"]["poses"] > 20, st       # poses cross masters too
    assert st["mates"]["robot_2"]["failed"] >= 2, st
    assert st["mates"]["robot_1"]["rejected"] == 0, st
    # 5. robot_2's SLAM node alone restarts: a new map in a new map frame, under the same master
    #    and map_exchange, which tells it from the map's start time and begins a new epoch
    t_slam = time.time()
    team["robot_2"].restart_slam(seed=99)
    wait_until(lambda: any("my SLAM map began anew" in txt and lvl == "WARN" for t, lvl, txt
                           in team["robot_2"].lines("map_exchange") if t >= t_slam), 30,
               "robot_2's map_exchange noticing its SLAM node's new map", rlist)
    for r in ("robot_0", "robot_1"):
        wait_until(lambda: any("[robot_2] began a new map frame" in txt
                               for t, _, txt in team[r].lines("map_exchange") if t >= t_slam), 40,
                   "%s following robot_2's new map frame" % r, rlist)
    assert all(r.alive() for r in rlist)
    # 6. robot_2's map_exchange alone restarts, under its running SLAM node: the same map, so the
    #    same map frame (the epoch its last run left on robot_2's master); teammates follow its
    #    new session and drop nothing placed in its frame
    def exchanging_again(r, since):
        """The first map `r` took from robot_2's new map_exchange (its new session) after
        `since`, and a map robot_2 took from `r` after that; then: lines of `r` from then on."""
        starts = [t for t, _, txt in team[r].lines("map_exchange") if t >= since
                  and "[robot_2] restarted its stream of [robot_2]'s map" in txt]
        if not (starts and team[r].received("robot_2", starts[0])
                and team["robot_2"].received(r, starts[0])):
            return None
        return [txt for t, _, txt in team[r].lines("map_exchange") if t >= starts[0]]

    team["robot_2"].stop_exchange()
    t_mx = time.time()
    team["robot_2"].start_exchange()
    for r in ("robot_0", "robot_1"):
        wait_until(lambda: exchanging_again(r, t_mx), 40,
                   "%s and the restarted map_exchange of robot_2 exchanging" % r, rlist)
        after = exchanging_again(r, t_mx)
        assert not any("[robot_2] began a new map frame" in txt for txt in after), after
    assert any("keeping its map frame" in txt for t, _, txt in team["robot_2"].lines("map_exchange")
               if t >= t_mx)
    # 7. the same, but robot_2's SLAM node restarts while its map_exchange is down: another map,
    #    so a new map frame, which both teammates follow
    team["robot_2"].stop_exchange()
    t_both = time.time()
    team["robot_2"].restart_slam(seed=123)
    team["robot_2"].start_exchange()
    for r in ("robot_0", "robot_1"):
        wait_until(lambda: exchanging_again(r, t_both), 40,
                   "%s and robot_2's map_exchange after both restarted" % r, rlist)
        wait_until(lambda: any("[robot_2] began a new map frame" in txt
                               for txt in exchanging_again(r, t_both)), 20,
                   "%s following robot_2's new map frame" % r, rlist)
    assert any("not the one my last run had" in txt for t, _, txt
               in team["robot_2"].lines("map_exchange") if t >= t_both)
    assert all(r.alive() for r in rlist)
    # no update was ever taken for a new map: one restart on robot_2, none anywhere else
    for r in ROBOTS:
        anew = [t for t, _, txt in team[r].lines("map_exchange") if "my SLAM map began anew" in txt]
        assert len(anew) == (r == "robot_2") and all(t >= t_slam for t in anew), (r, anew)
    assert time.monotonic() - t_begin < 300


# ---- the same three masters over a lossy network -------------------------------------------
LOSS_PCT = 30


def _lossy_main(logdir, loss_pct):
    """Run inside a fresh network namespace (see the test below); returns an exit status."""
    subprocess.run(["ip", "link", "set", "lo", "up"], check=True)
    # drop loss_pct % of what goes *to* the exchange transport port (data and SYNs; the replies
    # are not dropped, so lost segments show as TCP retransmissions and connect retries)
    subprocess.run(["nft", "add table inet mrslam_loss"], check=True)
    subprocess.run(["nft", "add chain inet mrslam_loss out { type filter hook output priority 0 ; }"],
                   check=True)
    subprocess.run(["nft", "add rule inet mrslam_loss out tcp dport %d numgen random mod 100 < %d counter drop"
                    % (TRANSPORT_PORT, loss_pct)], check=True)
    servers = _start_standins()
    robots = {p: Robot(p, logdir) for p in ROBOTS}
    try:
        for r in robots.values():
            r.start_master()
        for r in robots.values():
            r.start_nodes()
        t0 = time.time()
        wait_until(lambda: all(len(robots[r].received(s, t0)) >= 2 for r in ROBOTS for s in ROBOTS
                               if r != s), 150, "2 maps over each lossy link", list(robots.values()))
        fails = sum(len(robots[r].failures(s)) for r in ROBOTS for s in ROBOTS if r != s)
        rules = subprocess.run(["nft", "list", "table", "inet", "mrslam_loss"], capture_output=True,
                               text=True).stdout
        m = re.search(r"counter packets (\d+)", rules)
        dropped = int(m.group(1)) if m else 0
        assert dropped > 0, "the drop rule dropped nothing:\n" + rules
        for r in ROBOTS:
            for s in ROBOTS:
                if r != s:
                    assert {crc for _, _, crc in robots[r].received(s)} <= robots[s].sent(r)
            errors = [txt for t, lvl, txt in robots[r].lines("map_exchange") if lvl == "ERROR"]
            assert errors == [], errors
        assert all(r.alive() for r in robots.values())
        print("lossy run: %d %% of transport segments dropped (%d packets), %d failed map transfers "
              "logged, every link delivered >= 2 maps with matching CRCs" % (loss_pct, dropped, fails))
        return 0
    finally:
        for r in robots.values():
            r.kill()
        for s in servers:
            s.stop()


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("nft") is None or shutil.which("unshare") is None,
                    reason="needs root, nft and unshare for a private network namespace")
def test_three_masters_over_a_lossy_network(tmp_path):
    """In a private network namespace, nftables drops 30 % of the exchange transport's packets."""
    cmd = ["unshare", "-n", sys.executable, os.path.abspath(__file__), "--lossy", str(tmp_path),
           str(LOSS_PCT)]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    except subprocess.TimeoutExpired as e:
        raise AssertionError("lossy run did not finish in 240 s: %s" % (e.stdout,))
    print(p.stdout[-3000:])
    if p.returncode != 0 and "unshare failed" in p.stderr:
        pytest.skip("cannot create a network namespace here: %s" % p.stderr.strip())
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "every link delivered" in p.stdout


if __name__ == "__main__" and len(sys.argv) == 4 and sys.argv[1] == "--lossy":
    sys.exit(_lossy_main(sys.argv[2], int(sys.argv[3])))
