"""Worlds: concrete planning spaces (the 2D maze, robot arms)."""
