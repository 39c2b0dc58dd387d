"""static_radio node: olsrd txtinfo/jsoninfo stand-ins for a team whose radio is not simulated.

For bag playback (launch/team_bag.launch) there is no simulator to model the
radio: this node serves, on the loopback address (from ``~robots_file``) of
each of the first ``~count`` robots of the table, port ``~olsrd_port`` (unset
or empty: the plugin's default, 2006 txtinfo, 9090 jsoninfo), a reply of the
``~olsrd_plugin`` (txtinfo, default, or jsoninfo) in which every other
listed robot is a symmetric neighbour with LQ = NLQ = ``~link_quality``
(0..1, default 1.0). Non-loopback addresses are refused.
"""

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


def main():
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
