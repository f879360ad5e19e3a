"""Shared fixtures: the Mitsuba backend (skips when unavailable) and small scenes."""

from __future__ import annotations

import numpy as np
import pytest

from mi_pipeline.scene.mesh import merge_parts
from mi_pipeline.scene import primitives as P


@pytest.fixture(scope="session")
def mi():
    """The configured mitsuba module; skips the test when no variant can start."""
    from mi_pipeline import backend

    try:
        return backend.mitsuba()
    except backend.BackendError as e:
        pytest.skip(str(e))


@pytest.fixture
def box_room():
    """A floor plane at y=0 (10 m square) and a 1 m box centred at (0, 0.5, -3)."""
    floor = P.box((0.0, -0.05, 0.0), (10.0, 0.1, 10.0))
    cube = P.box((0.0, 0.5, -3.0), (1.0, 1.0, 1.0))
    return merge_parts([("floor", "floor", *floor), ("cube", "furniture", *cube)], name="box_room")


@pytest.fixture(scope="session")
def bedroom_uv():
    """The shipped bedroom with its UV atlas."""
    from mi_pipeline.scene.procedural import bedroom
    from mi_pipeline.scene.unwrap import unwrap

    return unwrap(bedroom(0))[0]


def rel_err(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)) / np.maximum(np.abs(np.asarray(b)), 1e-12)
