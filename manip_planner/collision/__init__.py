"""Collision: the MuJoCo world, the sphere broad phase, state validity and the motion validators."""
