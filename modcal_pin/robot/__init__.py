"""The robot: its Pinocchio model, kinematic structure, loading, SE(3) helpers and URDF checks."""
