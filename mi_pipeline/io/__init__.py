"""File I/O at the edges: images (PNG/EXR) and the run directory."""
