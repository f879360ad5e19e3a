"""Cameras stored in scene files: glTF camera nodes and Mitsuba XML sensors.

Both become :class:`~mi_pipeline.camera.Camera` objects in the file's world frame, in
file order, named 00, 01, ...
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mi_pipeline.camera import Camera, from_gltf
from mi_pipeline.scene.gltf_plain import gltf_json, trs_matrices

# Image height of a glTF camera (glTF stores only an aspect ratio).
GLTF_HEIGHT = 512


def _node_matrix(node: dict) -> np.ndarray:
    """(4, 4) local transform of a glTF node (``matrix`` column-major, or T * R * S)."""
    if "matrix" in node:
        return np.asarray(node["matrix"], np.float64).reshape(4, 4).T
    return trs_matrices([node.get("translation", (0.0, 0.0, 0.0))], [node.get("rotation", (0.0, 0.0, 0.0, 1.0))],
                        [node.get("scale", (1.0, 1.0, 1.0))])[0]


def rigid(m: np.ndarray) -> np.ndarray:
    """``m`` with its rotation columns normalized (a node's scale does not scale a camera)."""
    out = np.array(m, np.float64)
    out[:3, :3] /= np.linalg.norm(out[:3, :3], axis=0, keepdims=True)
    return out


def gltf_cameras(path: str | Path) -> list[Camera]:
    """Perspective cameras of a glTF/GLB file's default scene, in node order.

    A camera looks down its node's local -Z with +Y up (glTF); ``yfov`` is the vertical
    field of view and ``aspectRatio`` (default 1) sets the width of a
    :data:`GLTF_HEIGHT`-pixel-high image. Orthographic cameras are skipped.
    """
    doc = gltf_json(Path(path))
    cams_def, nodes = doc.get("cameras", []), doc.get("nodes", [])
    if not cams_def:
        return []
    scenes = doc.get("scenes", [{"nodes": list(range(len(nodes)))}])
    roots = scenes[doc.get("scene", 0)].get("nodes", []) if scenes else []
    found: list[tuple[int, np.ndarray, dict]] = []
    stack = [(i, np.eye(4)) for i in roots]
    while stack:
        i, parent = stack.pop()
        world = parent @ _node_matrix(nodes[i])
        if "camera" in nodes[i] and cams_def[nodes[i]["camera"]].get("type") == "perspective":
            found.append((i, world, cams_def[nodes[i]["camera"]]["perspective"]))
        stack.extend((c, world) for c in nodes[i].get("children", []))
    out = []
    for k, (_, world, persp) in enumerate(sorted(found, key=lambda t: t[0])):
        aspect = float(persp.get("aspectRatio") or 1.0)
        width = max(1, int(round(GLTF_HEIGHT * aspect)))
        out.append(from_gltf(rigid(world), float(persp["yfov"]), width, GLTF_HEIGHT, f"{k:02d}"))
    return out


def mitsuba_cameras(mscene: Any) -> list[Camera]:
    """Perspective sensors of a loaded Mitsuba scene, in file order (Mitsuba keeps it).

    Mitsuba's sensor ``to_world`` has our columns (left, up, forward); its field of view
    is read as ``x_fov`` after Mitsuba applied ``fov_axis``; the film size is the image size.
    """
    from mi_pipeline import backend

    mi = backend.mitsuba()
    out = []
    for sensor in mscene.sensors():
        params = mi.traverse(sensor)
        if "x_fov" not in params:
            continue
        m = np.asarray(sensor.world_transform().matrix, np.float64).reshape(4, 4)
        w, h = (int(x) for x in sensor.film().size())
        fov = float(np.asarray(params["x_fov"]).reshape(-1)[0])
        out.append(Camera(rigid(m), fov, w, h, f"{len(out):02d}"))
    return out
