"""The dataset's standard layout: one folder per scene, readable without mi_pipeline.

``DIR/<scene_id>/`` holds

- ``transforms.json``: nerfstudio's camera file. ``camera_model`` OPENCV without distortion,
  and per frame its ``fl_x fl_y cx cy w h`` in pixels (pixel centres at half-integers; random
  views draw their own field of view; those all frames share are also written once at the top)
  and its ``transform_matrix`` (camera-to-world, OpenGL camera axes: +x right, +y up, +z backward;
  world Y up, metres) with one path per buffer (:data:`FRAME_FILES`). Its ``mi_pipeline``
  block names the scene, split, seeds and conventions. Written last: a folder without it is
  not a scene.
- ``scene.glb`` (the room with its GT PBR atlas and the frames' cameras), ``scene.xml`` +
  ``mesh.ply`` + ``textures/`` (Mitsuba 3, with the lighting used), ``parts.json`` (part id ->
  name, category, material) and ``lighting.json`` (:func:`mi_pipeline.render.lighting.describe`,
  plus the tonemap exposure), environment images as EXR beside them.

Per-frame buffers (``NN`` = the frame's name): ``images/NN.png`` sRGB 8-bit display image
(tonemapped, denoised by default); ``hdr/NN.exr`` linear radiance (raw path-traced, half
float); ``depth/NN.exr`` camera z in metres (float32, 0 = no surface); ``normals/NN.exr`` world
shading normals (half float, 0 = no surface); ``basecolor/NN.png`` sRGB-encoded 16-bit;
``roughness/NN.png`` perceptual roughness and ``metallic/NN.png``, linear 16-bit; ``parts/NN.png``
16-bit part id (0 = no surface); ``masks/NN.png`` 8-bit, 255 where a surface covers the pixel
centre. Material maps are anti-aliased like the benchmark's GT, 0 off the mask.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mi_pipeline.camera import Camera, to_nerfstudio
from mi_pipeline.io.cameras import transforms_cameras
from mi_pipeline.io.images import linear_to_srgb, read_exr, read_png, srgb_to_linear, write_exr, write_png

# transforms.json frame key -> (folder, suffix) of each per-frame buffer.
FRAME_FILES: dict[str, tuple[str, str]] = {
    "file_path": ("images", ".png"),
    "hdr_file_path": ("hdr", ".exr"),
    "depth_file_path": ("depth", ".exr"),
    "normal_file_path": ("normals", ".exr"),
    "basecolor_file_path": ("basecolor", ".png"),
    "roughness_file_path": ("roughness", ".png"),
    "metallic_file_path": ("metallic", ".png"),
    "part_file_path": ("parts", ".png"),
    "mask_file_path": ("masks", ".png"),
}
TRANSFORMS = "transforms.json"
INTRINSICS = ("fl_x", "fl_y", "cx", "cy", "w", "h")  # a frame's pinhole intrinsics in transforms.json
CONVENTIONS = {
    "world": "Y up, metres",
    "camera": "transform_matrix is camera-to-world in OpenGL axes (+x right, +y up, +z backward)",
    "intrinsics": "pixels, pixel centres at half-integers",
    "depth": "camera-space z (not ray length), metres, float32 EXR, 0 where no surface",
    "normals": "world-space unit shading normals, half-float EXR, 0 where no surface",
    "basecolor": "sRGB-encoded 16-bit PNG",
    "roughness": "perceptual roughness r (GGX alpha = r^2), linear 16-bit PNG",
    "metallic": "linear 16-bit PNG",
    "hdr": "linear radiance, raw path-traced estimate, half-float EXR",
    "image": "sRGB 8-bit PNG, tonemapped with lighting.json's exposure",
    "parts": "16-bit PNG of part ids (parts.json), 0 where no surface",
    "masks": "8-bit PNG, 255 where a surface covers the pixel centre",
}


@dataclass
class Frame:
    """One view's buffers, all (H, W[, 3]) float32 unless said otherwise.

    Attributes:
        camera: the view's camera (Mitsuba frame); its name names the files.
        rgb: sRGB-encoded display image in [0, 1].
        hdr: linear radiance.
        depth: camera z in metres, 0 where no surface.
        normal: world shading normals, 0 where no surface.
        basecolor: linear basecolor. roughness / metallic: in [0, 1].
        part: (H, W) int32 part id, 0 where no surface.
        mask: (H, W) bool surface coverage of the pixel centre.
    """

    camera: Camera
    rgb: np.ndarray
    hdr: np.ndarray
    depth: np.ndarray
    normal: np.ndarray
    basecolor: np.ndarray
    roughness: np.ndarray
    metallic: np.ndarray
    part: np.ndarray
    mask: np.ndarray


def frame_paths(name: str) -> dict[str, str]:
    """transforms.json key -> path (relative to the scene folder) of frame ``name``'s buffers."""
    return {key: f"{folder}/{name}{suffix}" for key, (folder, suffix) in FRAME_FILES.items()}


def write_frame(folder: Path, frame: Frame) -> dict:
    """Write ``frame``'s buffers under the scene ``folder``; returns its transforms.json entry."""
    paths = frame_paths(frame.camera.name)
    for rel in paths.values():
        (folder / rel).parent.mkdir(exist_ok=True)
    p = {k: folder / v for k, v in paths.items()}
    write_png(p["file_path"], frame.rgb)
    write_exr(p["hdr_file_path"], frame.hdr, half=True)
    write_exr(p["depth_file_path"], frame.depth)
    write_exr(p["normal_file_path"], frame.normal, half=True)
    write_png(p["basecolor_file_path"], linear_to_srgb(frame.basecolor), bits=16)
    write_png(p["roughness_file_path"], frame.roughness, bits=16)
    write_png(p["metallic_file_path"], frame.metallic, bits=16)
    write_png(p["part_file_path"], np.asarray(frame.part, np.uint16))
    write_png(p["mask_file_path"], np.asarray(frame.mask, bool))
    return {**paths, "name": frame.camera.name, **to_nerfstudio(frame.camera)}


def read_frame(folder: str | Path, entry: dict, camera: Camera) -> Frame:
    """The buffers of one transforms.json ``entry`` of the scene ``folder`` (inverse of :func:`write_frame`)."""
    folder = Path(folder)

    def path(key: str) -> Path:
        p = folder / entry[key]
        if not p.is_file():
            raise ValueError(f"{p}: listed in {folder / TRANSFORMS} but missing")
        return p

    mask = read_png(path("mask_file_path"), as_float=False) > 0
    return Frame(camera, read_png(path("file_path")), read_exr(path("hdr_file_path")), read_exr(path("depth_file_path")),
                 read_exr(path("normal_file_path")), srgb_to_linear(read_png(path("basecolor_file_path"))),
                 read_png(path("roughness_file_path")), read_png(path("metallic_file_path")),
                 read_png(path("part_file_path"), as_float=False).astype(np.int32), mask)


def read_transforms(folder: str | Path) -> tuple[dict, list[Camera]]:
    """A scene folder's transforms.json and its frames' cameras (Mitsuba frame; named after their images, as the
    frames are; read as :func:`~mi_pipeline.io.cameras.transforms_cameras` reads any transforms.json)."""
    path = Path(folder) / TRANSFORMS
    if not path.is_file():
        raise ValueError(f"{folder}: not a dataset scene ({TRANSFORMS} is missing)")
    doc = json.loads(path.read_text())
    return doc, transforms_cameras(doc, path)


def transforms_doc(frames: Sequence[dict], info: dict) -> dict:
    """The transforms.json document: the frame entries (each with its intrinsics), once more at the
    top every intrinsic that all frames share (for readers of shared intrinsics), our ``info``."""
    shared = {k: frames[0][k] for k in INTRINSICS if all(f[k] == frames[0][k] for f in frames)}
    return {"camera_model": "OPENCV", **shared, "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0,
            "frames": list(frames), "mi_pipeline": {**info, "conventions": CONVENTIONS}}


def write_scene_folder(folder: str | Path, scene, atlas, frames: Sequence[Frame], lighting: dict,
                       environment: dict[str, np.ndarray], parts: list[dict], info: dict,
                       spp: int, max_depth: int) -> None:
    """Write one scene of the layout into ``folder``, atomically (a temporary sibling renamed at the end).

    Args:
        scene: the UV-mapped :class:`~mi_pipeline.scene.mesh.Scene`. atlas: its GT
            :class:`~mi_pipeline.render.groundtruth.MaterialAtlas`.
        frames: the rendered views (one size). lighting: lighting.json's content;
            environment: its environment images (file -> lat-long (H, W, 3) float32).
        parts: parts.json's entries. info: transforms.json's ``mi_pipeline`` block.
        spp / max_depth: the path tracing the frames were rendered with (scene.xml's integrator).
    """
    from mi_pipeline.export.common import write_texture_pngs
    from mi_pipeline.export.gltf import gltf_cameras, write_glb
    from mi_pipeline.export.mitsuba_xml import emitters_xml, write_mitsuba_xml
    from mi_pipeline.io.ply import write_ply

    folder = Path(folder)
    tmp = folder.with_name(folder.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    entries = [write_frame(tmp, f) for f in frames]
    cams = [f.camera for f in frames]
    write_glb(tmp / "scene.glb", scene.vertices, scene.faces, scene.uv, atlas.basecolor, atlas.roughness,
              atlas.metallic, scene.normals, cameras=gltf_cameras(cams))
    (tmp / "textures").mkdir()
    write_texture_pngs(tmp / "textures", atlas.basecolor, atlas.roughness, atlas.metallic)
    write_ply(tmp / "mesh.ply", scene.vertices, scene.faces, scene.uv, scene.normals, scene.face_part)
    for file, image in environment.items():
        write_exr(tmp / file, image)
    c0 = cams[0]
    write_mitsuba_xml(tmp / "scene.xml", "mesh.ply", "textures/basecolor.png", "textures/roughness.png",
                      "textures/metallic.png", emitters_xml(lighting["emitters"]), c0.to_world, c0.fov_x_deg,
                      c0.width, c0.height, spp, max_depth)
    (tmp / "parts.json").write_text(json.dumps({"parts": parts}, indent=1))
    (tmp / "lighting.json").write_text(json.dumps(lighting, indent=1))
    (tmp / TRANSFORMS).write_text(json.dumps(transforms_doc(entries, info), indent=1))
    if folder.exists():
        shutil.rmtree(folder)
    os.replace(tmp, folder)
