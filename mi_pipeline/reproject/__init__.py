"""Warping views into each other with Dr.Jit: depth-tested reprojection and visibility."""

from mi_pipeline.reproject.warp import ReprojectResult, reproject

__all__ = ["ReprojectResult", "reproject"]
