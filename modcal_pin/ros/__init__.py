"""Into a ROS 2 stack: xacro robots read directly, calibrations written as xacro overlays and as
Universal Robots kinematics files, and the axis structure analytic IK solvers rely on, checked."""
