"""Publishing while a node shuts down.

rospy closes every topic in its pre-shutdown hooks, before ``rospy.is_shutdown()`` is true,
while subscriber callbacks, timers and the nodes' own threads may still run. A publish then
raises ``ROSException("publish() to a closed topic")``, and rospy logs the callback's
traceback as an error. :func:`shutting_down` is true from the moment shutdown is requested;
:func:`quiet_at_shutdown` wraps a callback or thread body so that this one exception, at that
moment, ends it quietly. Any other exception, or a closed topic while the node runs, still
propagates.
"""

import functools

import rospy


def shutting_down():
    """True from the moment the node's shutdown is requested (before ``rospy.is_shutdown()``)."""
    return bool(rospy.core.is_shutdown_requested())


def quiet_at_shutdown(fn):
    """Decorator: a ``rospy.ROSException`` raised by ``fn`` while the node shuts down is dropped."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except rospy.ROSException:
            if shutting_down():
                return None
            raise
    return wrapper
