"""The ``views`` stage: scene + cameras + G-buffers into a run directory."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from mi_pipeline.camera import Camera, cameras_to_json, paper_schedule
from mi_pipeline.configs import ViewsConfig
from mi_pipeline.io.cameras import check_camera_names, read_given_cameras
from mi_pipeline.io.rundir import RunDir, hash_inputs
from mi_pipeline.io.scene_files import write_scene
from mi_pipeline.io.views import write_gbuffers
from mi_pipeline.render import mitsuba_scene
from mi_pipeline.render.freespace import FreeSpace, room_schedule
from mi_pipeline.render.gbuffers import render_gbuffers
from mi_pipeline.scene.loaders import load
from mi_pipeline.scene.mesh import Scene, SceneError
from mi_pipeline.scene.procedural import SCENES
from mi_pipeline.scene.unwrap import unwrap
from mi_pipeline.scene.uvlayout import texel_efficiency


AUTO_RES = (384, 384)
"""Image size W H of the automatic 5-view schedule when none is given."""


def run_views(scene_spec: str, out: str | Path, cfg: ViewsConfig = ViewsConfig(), progress: bool = True) -> RunDir:
    """Load/build the scene, unwrap it, set up cameras and write every view's G-buffers.

    ``cfg.cameras`` names a cameras.json (the views as they are, in the run's frame) or a
    nerfstudio transforms.json, whose frames, in the scene file's frame, take the place of the
    file's own cameras. Without a cameras.json, a scene with 5 or more cameras gives the views as they
    are; otherwise a schedule starts from the scene's first view (the file's first camera, or an
    automatic one): ``cfg.schedule`` "room" (the default for a room file) adds views standing about
    the room that see what the others did not (:func:`~mi_pipeline.render.freespace.room_schedule`),
    "paper" (the default for an object and the shipped scenes) the paper's four orbiting views, each
    kept in free space and, where the orbit allows, seeing as deep into the room as half the first
    view does. (In a closed room, the first view is the file's first camera inside it, else the automatic
    view: :func:`~mi_pipeline.scene.loaders.load`.)
    ``cfg.res`` (W, H) resizes every camera, keeping its horizontal field of view (the
    automatic schedule defaults to :data:`AUTO_RES`; file cameras keep their size).
    ``cfg.uv``: "keep" a file's valid UV layout (see :func:`~mi_pipeline.scene.unwrap.unwrap`)
    or always unwrap with "xatlas"; one line on stderr says which was used and its texel
    efficiency. ``cfg.up`` and ``cfg.scale`` bring a file to Y up and meters
    (:func:`~mi_pipeline.scene.loaders.load`).
    Raises SceneError / ValueError before anything is written when the input is bad.
    """
    run = RunDir(out)
    given, in_file_frame = read_given_cameras(cfg.cameras) if cfg.cameras is not None else (None, False)
    scene = load(scene_spec, seed=cfg.seed, up=cfg.up, scale=cfg.scale, cameras=given if in_file_frame else None)
    res = cfg.res
    if given is not None and not in_file_frame:
        cams, schedule = given, "given"
    elif len(scene.cameras) >= 5:
        cams, schedule = scene.cameras, "given"
    else:
        if scene.first_view is None:
            raise SceneError(f"{scene_spec}: the scene has no first view; pass --cameras")
        cams, schedule = _schedule(scene, scene_spec, cfg, FreeSpace(scene))
        # An automatic first view (no camera in the file, or none inside its closed room) sets the size.
        automatic = not any(np.array_equal(c.to_world, scene.first_view.to_world) for c in scene.cameras)
        res = res or (AUTO_RES if automatic else None)
    if res is not None:
        cams = [c.with_size(*res) for c in cams]
    check_camera_names(cams)
    config = {"scene": scene_spec, "seed": cfg.seed, "res": res, "schedule": cfg.schedule, "room_views": cfg.room_views,
              "d_lon": cfg.d_lon_deg, "d_lat": cfg.d_lat_deg, "uv": cfg.uv, "up": cfg.up, "scale": cfg.scale}
    key = hash_inputs({**config, "cameras": cameras_to_json(cams)}, scene_spec if Path(scene_spec).is_file() else None)
    if run.is_current("views", key):
        return run
    with run.stage("views", key, config) as tmp:
        scene, uv_method = unwrap(scene, uv=cfg.uv)
        mi_scene = mitsuba_scene.scene(scene)
        space = FreeSpace(scene, mi_scene)
        for c in cams:
            if space.inside_solid(c.origin):
                raise SceneError(f"camera '{c.name}' at {c.origin.round(3).tolist()} is inside the scene's geometry")
        efficiency = texel_efficiency(scene.uv, scene.faces)
        # Said with or without progress: like the loader's notes, it tells what became of the file.
        print(f"uv: {uv_method}, texel efficiency {100 * efficiency:.0f}%", file=sys.stderr)
        if schedule != "given":
            print(f"views: {len(cams)}, the {schedule} schedule", file=sys.stderr)
        write_scene(tmp / "scene", scene)
        (tmp / "cameras.json").write_text(json.dumps(cameras_to_json(cams), indent=2))
        for c in tqdm(cams, desc="views", disable=not progress, leave=False):
            write_gbuffers(tmp / "views" / c.name, render_gbuffers(mi_scene, scene, c))
    run.update_stage("views", uv_method=uv_method, uv_efficiency=efficiency, schedule=schedule)
    return run


def _schedule(scene: Scene, scene_spec: str, cfg: ViewsConfig, space: FreeSpace) -> tuple[list[Camera], str]:
    """The views of ``cfg.schedule`` from ``scene``'s first view (see :func:`run_views`) and the schedule's name, "room" or "paper"."""
    schedule = cfg.schedule
    if schedule == "auto":
        schedule = "room" if space.is_walled and scene_spec not in SCENES else "paper"
    elif schedule == "room" and not space.is_walled:
        raise SceneError(f"{scene_spec}: the room schedule needs a room, and this scene is an object seen from outside; "
                         "pass --views.schedule paper")
    if schedule == "room":
        cams = room_schedule(space, scene.first_view, cfg.room_views)
        if len(cams) == cfg.room_views:
            return cams, "room"
        print(f"{scene_spec}: no place to stand in the room's free space: the paper schedule instead", file=sys.stderr)
    return paper_schedule(scene.first_view, scene.target, cfg.d_lon_deg, cfg.d_lat_deg, free=space.free,
                          open_view=space.open_test(scene.first_view)), "paper"
