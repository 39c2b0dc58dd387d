# Used by catkin_python_setup() only; never run by hand.
from setuptools import setup
from catkin_pkg.python_setup import generate_distutils_setup

setup(**generate_distutils_setup(
    packages=['mrslam', 'mrslam.sim', 'mrslam.olsr', 'mrslam.nodes', 'mrslam.cli'],
    package_dir={'': 'src'},
))
