"""mi_pipeline: fast appearance modeling of 3D scenes with Mitsuba 3.

Untextured indoor geometry + a prompt -> a relightable SVBRDF texture atlas (basecolor,
roughness, metallic), with every step measured. Stages are folders (scene, render, generate, svbrdf, atlas,
export, evaluate); they talk through a run directory (:mod:`mi_pipeline.io.rundir`).
"""

__version__ = "0.1.0"
