"""map_exchange's publishing on a teammate's topics when the topic is gone: a teammate that
departed meanwhile, or the node shutting down (rospy closes every topic while a pose callback
may still run: e2e_meet3 once logged "bad callback ... publish() to a closed topic" at the
end of the test). Any other failure to publish still reaches rospy's callback error log."""

from devel_space import run_with_devel  # noqa: E402 (this folder is on sys.path)

CHECK = r'''
import types
import rospy
from mrslam.nodes import map_exchange as mx

class ClosedTopic:
    def publish(self, msg):
        raise rospy.ROSException("publish() to a closed topic")

shutting_down = [False]
rospy.core.is_shutdown_requested = lambda: shutting_down[0]
mate = types.SimpleNamespace(closed=False)

try:
    mx.MapExchangeNode._publish(mate, ClosedTopic(), object())
    raise SystemExit("a closed topic while running was not reported")
except rospy.ROSException:
    pass
shutting_down[0] = True
mx.MapExchangeNode._publish(mate, ClosedTopic(), object())     # quiet while shutting down
shutting_down[0] = False
mate.closed = True
mx.MapExchangeNode._publish(mate, ClosedTopic(), object())     # quiet: the teammate departed
print("ok")
'''


def test_a_closed_topic_is_quiet_only_while_shutting_down_or_after_the_teammate_left():
    p = run_with_devel(CHECK)
    assert p.returncode == 0 and p.stdout.strip().endswith("ok"), p.stdout + p.stderr
