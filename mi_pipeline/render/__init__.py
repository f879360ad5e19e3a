"""Mitsuba rendering: G-buffers, ground-truth material buffers, path tracing, relighting."""
