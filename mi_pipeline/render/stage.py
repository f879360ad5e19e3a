"""The ``views`` stage: scene + cameras + G-buffers into a run directory."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from tqdm import tqdm

from mi_pipeline.camera import Camera, cameras_from_json, cameras_to_json, paper_schedule
from mi_pipeline.io.rundir import RunDir, hash_inputs
from mi_pipeline.io.scene_files import write_scene
from mi_pipeline.io.views import write_gbuffers
from mi_pipeline.render import mitsuba_scene
from mi_pipeline.render.freespace import FreeSpace
from mi_pipeline.render.gbuffers import render_gbuffers
from mi_pipeline.scene.loaders import load
from mi_pipeline.scene.mesh import SceneError
from mi_pipeline.scene.unwrap import unwrap
from mi_pipeline.scene.uvlayout import texel_efficiency


def read_cameras_file(path: str | Path) -> list[Camera]:
    """Cameras from a cameras.json file; ValueError with one line when malformed."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such cameras file")
    try:
        doc = json.loads(p.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{p}: not valid JSON ({e.msg} at line {e.lineno})") from None
    try:
        return cameras_from_json(doc)
    except ValueError as e:
        raise ValueError(f"{p}: {e}") from None


def run_views(
    scene_spec: str,
    out: str | Path,
    cameras_file: str | Path | None = None,
    res: tuple[int, int] | None = None,
    seed: int = 0,
    d_lon_deg: float = 25.0,
    d_lat_deg: float = 25.0,
    progress: bool = True,
    uv: str = "keep",
    up: str = "y",
    scale: float | None = None,
) -> RunDir:
    """Load/build the scene, unwrap it, set up cameras and write every view's G-buffers.

    Without ``cameras_file``, a scene file with 5 or more cameras gives the views as they
    are; otherwise the paper's 5-view schedule is built from the scene's first view (the
    file's first camera, or an automatic one), every camera kept in free space. ``res``
    (W, H) resizes every camera, keeping its horizontal field of view. ``uv``: "keep" a
    file's valid UV layout (see :func:`~mi_pipeline.scene.unwrap.unwrap`) or always
    unwrap with "xatlas"; one line on stderr (with ``progress``) says which was used and
    its texel efficiency. ``up`` ('y' or 'z') and ``scale`` (None: detect centimetres /
    millimetres) bring a file to Y up and meters (:func:`~mi_pipeline.scene.loaders.load`).
    Raises SceneError / ValueError before anything is written when the input is bad.
    """
    run = RunDir(out)
    scene = load(scene_spec, seed=seed, up=up, scale=scale)
    if cameras_file is not None:
        cams = read_cameras_file(cameras_file)
    elif len(scene.cameras) >= 5:
        cams = scene.cameras
    else:
        if scene.first_view is None:
            raise SceneError(f"{scene_spec}: the scene has no first view; pass --cameras")
        cams = paper_schedule(scene.first_view, scene.target, d_lon_deg, d_lat_deg, free=FreeSpace(scene).free)
    if res is not None:
        cams = [c.with_size(*res) for c in cams]
    config = {"scene": scene_spec, "seed": seed, "res": res, "d_lon": d_lon_deg, "d_lat": d_lat_deg, "uv": uv, "up": up,
              "scale": scale}
    key = hash_inputs({**config, "cameras": cameras_to_json(cams)}, scene_spec if Path(scene_spec).is_file() else None)
    if run.is_current("views", key):
        return run
    scene, uv_method = unwrap(scene, uv=uv)
    mi_scene = mitsuba_scene.scene(scene)
    space = FreeSpace(scene, mi_scene)
    for c in cams:
        if space.inside_solid(c.origin):
            raise SceneError(f"camera '{c.name}' at {c.origin.round(3).tolist()} is inside the scene's geometry")
    efficiency = texel_efficiency(scene.uv, scene.faces)
    if progress:
        print(f"uv: {uv_method}, texel efficiency {100 * efficiency:.0f}%", file=sys.stderr)
    with run.stage("views", key, {**config, "uv_method": uv_method, "uv_efficiency": efficiency}) as tmp:
        write_scene(tmp / "scene", scene)
        (tmp / "cameras.json").write_text(json.dumps(cameras_to_json(cams), indent=2))
        for c in tqdm(cams, desc="views", disable=not progress, leave=False):
            write_gbuffers(tmp / "views" / c.name, render_gbuffers(mi_scene, scene, c))
    return run
