"""Sphere broad phase in front of MuJoCo: covering spheres, compiled kernels, packed robot and scene."""
