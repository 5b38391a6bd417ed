"""Broad phase in front of MuJoCo: sphere models of the robot's collision geometry."""
