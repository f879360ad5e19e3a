"""mi_pipeline: fast appearance modeling of 3D scenes with Mitsuba 3.

Untextured indoor geometry + a prompt -> a relightable SVBRDF texture atlas (basecolor,
roughness, metallic), with every step measured. See DESIGN.md for the architecture.
"""

__version__ = "0.1.0"
