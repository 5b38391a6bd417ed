"""Benchmarks and studies: the 2D maze reproduction study, and the planner benchmark."""
