"""static_radio node: olsrd txtinfo/jsoninfo stand-ins for a team whose radio is not simulated.

For bag playback (launch/team_bag.launch) there is no simulator to model the
radio: this node serves, on the loopback address (from ``~robots_file``) of
each of the first ``~count`` robots of the table, port ``~olsrd_port`` (unset
or empty: the plugin's default, 2006 txtinfo, 9090 jsoninfo), a reply of the
``~olsrd_plugin`` (txtinfo, default, or jsoninfo) in which every other
listed robot is a symmetric neighbour with LQ = NLQ = ``~link_quality``
(0..1, default 1.0). Non-loopback addresses are refused.

``rosrun mrslam static_radio --help`` prints what it does and its parameters and exits
without touching the network; any other ``--option`` is a one-line error (exit 2). ROS
arguments (``__name:=``, ``_param:=``, remappings) are left to rospy.
"""

import argparse
import sys

import rospy

from mrslam import team
from mrslam.nodes.rosconv import olsrd_plugin_port_from_params, robots_file_param
from mrslam.olsr import OlsrStandinServer
from mrslam.olsr.standin import LinkState, NeighborState, NodeState, lq_to_byte


def node_state(me, others, lq):
    b = lq_to_byte(lq)
    return NodeState(main_ip=me.ip, links=[LinkState(o.ip, b, b) for o in others],
                     neighbors=[NeighborState(o.ip, True, False, False, 3, [x.ip for x in others if x is not o])
                                for o in others])


PARAMETERS = """\
private parameters (set them as _name:=value on the rosrun line, or <param> in a launch file):
  ~robots_file    the robot table YAML (prefix, ip of every robot; required, no default:
                  e.g. _robots_file:=$(rospack find mrslam)/config/robots.yaml)
  ~count          serve the first COUNT robots of the table (default 0: all of them)
  ~link_quality   LQ = NLQ of every link, 0..1 (default 1.0: perfect links)
  ~olsrd_plugin   txtinfo (default) or jsoninfo: the olsrd plugin whose replies it serves
  ~olsrd_port     TCP port on every robot's address (unset or empty: the plugin's default,
                  2006 for txtinfo, 9090 for jsoninfo)

Every served robot lists every other served robot as a symmetric neighbour (links and
neighbours tables; no routes, no topology). Robots whose address is not loopback
(127.x.x.x) are not served (logged); a port already taken is logged and that robot
skipped. Runs until shut down.
example: rosrun mrslam static_radio _robots_file:=$(rospack find mrslam)/config/robots.yaml _count:=2
"""


def parse_args(argv):
    """Handles -h/--help (prints the usage, exits 0) and refuses unknown --options with one line
    (exit 2); everything else (rospy.myargv has removed the ROS name:=value arguments) is left
    alone. argv: the arguments without the program name."""
    ap = argparse.ArgumentParser(
        prog="static_radio", allow_abbrev=False, formatter_class=argparse.RawDescriptionHelpFormatter,
        usage="rosrun mrslam static_radio [_robots_file:=FILE] [_count:=N] [_link_quality:=LQ] "
              "[_olsrd_plugin:=txtinfo|jsoninfo] [_olsrd_port:=PORT]",
        description="olsrd txtinfo/jsoninfo stand-in for a team whose radio is not simulated (bag\n"
                    "playback, launch/team_bag.launch): one node serves every robot of a robot table,\n"
                    "on each robot's loopback address, the reply olsrd's info plugin would give with\n"
                    "every other robot a symmetric neighbour at a fixed link quality, so that each\n"
                    "robot's robot_table node finds its teammates as on a real mesh.",
        epilog=PARAMETERS)
    args, rest = ap.parse_known_args(argv)
    unknown = [a for a in rest if a.startswith("--") and a != "--"]
    if unknown:
        sys.stderr.write("static_radio: unknown option %s (it takes ROS parameters such as "
                         "_robots_file:=FILE; see static_radio --help)\n" % unknown[0])
        raise SystemExit(2)
    return args


def main(argv=None):
    parse_args(rospy.myargv(sys.argv if argv is None else argv)[1:])
    rospy.init_node("static_radio")
    try:
        entries = team.load_robot_table(robots_file_param("static_radio"))
    except team.RobotTableError as e:
        rospy.logfatal("static_radio: %s", e)
        raise SystemExit(1)
    count = int(rospy.get_param("~count", 0))     # the first `count` robots of the table; 0: all
    robots = entries[:count] if count > 0 else entries
    lq = float(rospy.get_param("~link_quality", 1.0))
    plugin, port = olsrd_plugin_port_from_params("static_radio")
    servers = []
    for me in robots:
        if not me.ip.startswith("127."):
            rospy.logerr("static_radio: %s has the non-loopback address %s; not serving it", me.prefix, me.ip)
            continue
        others = [o for o in robots if o is not me]
        state = node_state(me, others, lq)
        srv = OlsrStandinServer(me.ip, port, lambda s=state: s, plugin=plugin)
        try:
            srv.start()
        except OSError as e:   # the port is taken (another olsrd or stand-in): say so and go on
            rospy.logerr("static_radio: cannot serve %s for %s on %s:%d: %s", plugin, me.prefix, me.ip, port, e)
            continue
        servers.append(srv)
        rospy.loginfo("static_radio: %s for %s on %s:%d, %d neighbours at LQ %.2f", plugin, me.prefix, me.ip,
                      port, len(others), lq)
    rospy.spin()
    for s in servers:
        s.stop()
