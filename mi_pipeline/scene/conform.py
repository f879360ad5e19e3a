"""Bring a loaded file into the project's frame: Y up, meters, no degenerate or duplicate faces.

Each step returns what it changed as a one-line note for the user.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mi_pipeline.camera import Camera
from mi_pipeline.scene.mesh import Scene

UP_CHOICES = ("y", "z")
# Z up (x, y, z) -> Y up (x, z, -y): a rotation of -90 degrees about X, as Blender's glTF exporter does.
_Z_TO_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def _transform(scene: Scene, cameras: list[Camera], m: np.ndarray) -> tuple[Scene, list[Camera]]:
    """``scene`` and ``cameras`` under the linear map ``m`` (3, 3): a rotation times a uniform scale."""
    rot = m / np.cbrt(np.linalg.det(m))
    normals = None if scene.normals is None else scene.normals @ rot.T
    out = replace(scene, vertices=scene.vertices @ m.T, normals=normals)
    moved = []
    for c in cameras:
        w = c.to_world.copy()
        w[:3, :3] = rot @ w[:3, :3]
        w[:3, 3] = m @ w[:3, 3]
        moved.append(replace(c, to_world=w))
    return out, moved


def orient(scene: Scene, cameras: list[Camera], up: str) -> tuple[Scene, list[Camera]]:
    """Rotate a file whose up axis is ``up`` ('y' or 'z') to Y up."""
    if up not in UP_CHOICES:
        raise ValueError(f"unknown up axis {up!r} (use one of {', '.join(UP_CHOICES)})")
    return (scene, cameras) if up == "y" else _transform(scene, cameras, _Z_TO_Y)


def unit_scale(extent: float) -> tuple[float, str | None]:
    """(factor to meters, unit name) guessed from the largest extent of a room-scale file.

    Hundreds of units (100 to 2000: rooms of 1 to 20 m) are centimetres; thousands (2000
    and up) are millimetres; anything smaller is taken as meters.
    """
    if extent >= 2000.0:
        return 0.001, "millimetres"
    if extent >= 100.0:
        return 0.01, "centimetres"
    return 1.0, None


def rescale(scene: Scene, cameras: list[Camera], scale: float | None) -> tuple[Scene, list[Camera], str | None]:
    """Scale to meters by ``scale``, or by :func:`unit_scale` when None; returns a note when it scaled."""
    lo, hi = scene.bbox
    extent = float(np.max(hi - lo))
    if scale is None:
        factor, unit = unit_scale(extent)
        note = None if unit is None else (f"the scene is {extent:.0f} units across: taken as {unit}, "
                                          f"scaled by {factor:g} to meters (pass scale=1 to keep the file's units)")
    else:
        if not (np.isfinite(scale) and scale > 0):
            raise ValueError(f"scale must be a positive number, got {scale}")
        factor, note = float(scale), None
    if factor == 1.0:
        return scene, cameras, note
    out, moved = _transform(scene, cameras, factor * np.eye(3))
    return out, moved, note


def clean_faces(scene: Scene) -> tuple[Scene, str | None]:
    """Drop zero-area faces and duplicate faces (the same three points, in any order or winding)."""
    v = scene.vertices.astype(np.float64)
    tol = 1e-6 * max(float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))), 1e-12)
    _, weld = np.unique(np.round(v / tol).astype(np.int64), axis=0, return_inverse=True)
    welded = np.sort(weld.reshape(-1)[scene.faces], axis=1)
    degenerate = (scene.face_areas() <= tol * tol) | (welded[:, 0] == welded[:, 1]) | (welded[:, 1] == welded[:, 2])
    _, first = np.unique(welded, axis=0, return_index=True)
    duplicate = np.ones(len(welded), bool)
    duplicate[first] = False
    duplicate &= ~degenerate
    drop = degenerate | duplicate
    if not drop.any() or drop.all():
        return scene, None
    keep = ~drop
    note = f"dropped {int(degenerate.sum())} degenerate and {int(duplicate.sum())} duplicate faces"
    return replace(scene, faces=scene.faces[keep], face_part=scene.face_part[keep]), note
