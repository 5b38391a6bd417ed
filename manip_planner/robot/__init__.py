"""Robots: descriptions (``robots/*.toml``), URDF and MJCF models, the ``Robot`` record and its loader."""
