"""Inverse rendering of the baked atlas: fit it to the views with Mitsuba's differentiable path tracer."""
