"""The SR4C arm: DH and inertial tables, URDF, Pinocchio model, inverse kinematics, feasibility."""
