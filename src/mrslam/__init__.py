"""mrslam: multi-robot 2D SLAM (see README.md).

Put first on ``sys.path`` (tools, benches), this source package still finds the message and
service modules catkin generates into the workspace's devel space (``mrslam.msg``,
``mrslam.srv``): every ``mrslam`` directory on ``sys.path`` is part of the package.
"""
from pkgutil import extend_path

__path__ = extend_path(__path__, __name__)
