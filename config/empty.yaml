# An empty parameter overlay (the default of launch/robot.launch slam_overlay).
{}
