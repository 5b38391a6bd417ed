"""Scenes: obstacle primitives, scene files (TOML, MJCF, MotionBenchMaker) and the rules of a robot cell."""
