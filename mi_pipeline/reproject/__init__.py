"""Warping views into each other with Dr.Jit: depth-tested reprojection and visibility."""
