"""Planning spaces: the interface (``base``), robot arms and the 2D maze."""
