"""ferl_drake.data when installed: the robot model (ranger_max.sdf) and the shipped policies."""
