"""Ground-truth SVBRDF training data: randomized rooms rendered into dataset shards.

Per scene: a random room (`rooms.random_room`), its UV atlas, the baked material atlas,
random cameras, and per view the path-traced HDR image, its tonemapped sRGB, the GT
basecolor / roughness / metallic buffers and the G-buffers (camera-z depth, camera-space
normals, coverage mask). One shard per scene; see `shards.py` for the format.
"""

from __future__ import annotations

import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from mi_pipeline.dataset import shards
from mi_pipeline.dataset.rooms import random_cameras, random_room, to_camera_space

EXTRA = "pip install 'mi_pipeline[ray]'"


def _u8(x: np.ndarray) -> np.ndarray:
    return np.round(np.clip(x, 0.0, 1.0) * 255.0).astype(np.uint8)


def scene_seed(seed: int, index: int) -> int:
    """The room seed of scene ``index`` in the dataset of ``seed``."""
    return int(np.random.default_rng([seed, index]).integers(2**31))


def render_scene(index: int, views: int, res: int, seed: int = 0, spp: int = 32,
                 atlas_size: int = 512) -> dict[str, np.ndarray]:
    """Render scene ``index`` of the dataset of ``seed``: the shard arrays of its ``views`` views
    at ``res`` x ``res`` (keys and dtypes of `shards.SHARD_DTYPES`)."""
    from mi_pipeline.atlas.rasterize import rasterize
    from mi_pipeline.io.images import linear_to_srgb
    from mi_pipeline.render import mitsuba_scene
    from mi_pipeline.render.gbuffers import render_gbuffers
    from mi_pipeline.render.groundtruth import bake_materials, gt_sampler, path_trace
    from mi_pipeline.render.lighting import tonemap
    from mi_pipeline.scene.unwrap import unwrap

    room_seed = scene_seed(seed, index)
    room = random_room(room_seed)
    scene, _ = unwrap(room.scene)
    atlas = bake_materials(rasterize(scene, atlas_size), room.materials())
    geometry = mitsuba_scene.scene(scene)
    lit = mitsuba_scene.scene(scene, mitsuba_scene.principled_bsdf(atlas.basecolor, atlas.roughness, atlas.metallic),
                              room.emitters)
    gt_lookup = gt_sampler(geometry, atlas)
    out: dict[str, list[np.ndarray]] = {k: [] for k in shards.SHARD_DTYPES}
    for v, cam in enumerate(random_cameras(geometry, scene, views, res, res, room_seed)):
        hdr = path_trace(lit, cam, spp, seed=room_seed + v)
        gt = gt_lookup(cam)
        gb = render_gbuffers(geometry, scene, cam)
        mask = gb.mask
        out["hdr"].append(hdr)
        out["rgb"].append(_u8(tonemap(hdr, room.exposure)))
        out["basecolor"].append(_u8(linear_to_srgb(gt["basecolor"])))
        out["roughness"].append(_u8(gt["roughness"]))
        out["metallic"].append(_u8(gt["metallic"]))
        out["depth"].append(np.where(mask, gb.depth, 0.0))
        out["normal"].append(np.where(mask[..., None], to_camera_space(gb.normal, cam), 0.0))
        out["mask"].append(mask)
    return {k: np.stack(v).astype(shards.SHARD_DTYPES[k]) for k, v in out.items()}


def _render_and_write(root: str, index: int, views: int, res: int, seed: int, spp: int, atlas_size: int) -> int:
    """Worker entry point: render scene ``index`` and write its shard; returns ``index``."""
    shards.write_shard(Path(root) / shards.shard_name(index), render_scene(index, views, res, seed, spp, atlas_size))
    return index


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ImportError(f"ray is not installed: {EXTRA}") from None
    return ray


def generate_dataset(
    out: str | Path,
    scenes: int,
    views_per_scene: int,
    res: int = 256,
    seed: int = 0,
    spp: int = 32,
    workers: int = 1,
    ray: str | None = None,
    atlas_size: int = 512,
    progress: bool = True,
) -> dict:
    """Render a ground-truth dataset of randomized rooms into ``out``; returns its manifest.

    Resumable: scenes whose shard exists are skipped, and the manifest is rebuilt from the
    shards. Deterministic: the same arguments give the same bytes.

    Args:
        out: dataset folder (created).
        scenes: number of randomized rooms (scene indices 0..scenes-1).
        views_per_scene: cameras rendered per room.
        res: square image side in pixels.
        seed: dataset seed (rooms, materials, lights, cameras, path-tracing noise).
        spp: path-tracing samples per pixel.
        workers: local processes (spawn); 1 renders in this process. Dr.Jit already uses
            every core, so more than 1 only pays off on many-core machines.
        ray: None for local rendering, else a Ray address ("auto" joins the running
            cluster; "local" starts one in-process) and scenes run as Ray tasks; needs the
            ``ray`` extra.
        atlas_size: side of the material atlas in texels.
        progress: show a tqdm bar with ETA.
    """
    from tqdm import tqdm

    for name, value, lo in (("scenes", scenes, 1), ("views_per_scene", views_per_scene, 1), ("res", res, 8),
                            ("spp", spp, 1), ("workers", workers, 1), ("atlas_size", atlas_size, 16)):
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < lo:
            raise ValueError(f"dataset: {name} must be an integer >= {lo}, got {value!r}")
    if not str(out):
        raise ValueError("dataset: out must be a folder path")
    rt = _import_ray() if ray is not None else None
    root = Path(out)
    root.mkdir(parents=True, exist_ok=True)
    todo = [i for i in range(scenes) if not (root / shards.shard_name(i)).is_file()]
    args = (views_per_scene, res, seed, spp, atlas_size)
    bar = tqdm(total=scenes, initial=scenes - len(todo), desc="dataset scenes", unit="scene",
               disable=not progress, file=sys.stderr)
    if rt is not None:
        connected = rt.is_initialized()
        if not connected:
            rt.init(address=None if ray == "local" else ray)
        try:
            task = rt.remote(render_scene)
            pending = {task.remote(i, *args): i for i in todo}
            while pending:
                ready, _ = rt.wait(list(pending), num_returns=1)
                i = pending.pop(ready[0])
                shards.write_shard(root / shards.shard_name(i), rt.get(ready[0]))
                bar.update(1)
        finally:
            # Leave a connection made by the caller alone; drop (or stop, for "local") our own.
            if not connected:
                rt.shutdown()
    elif workers == 1:
        for i in todo:
            _render_and_write(str(root), i, *args)
            bar.update(1)
    else:
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            for f in as_completed([pool.submit(_render_and_write, str(root), i, *args) for i in todo]):
                f.result()
                bar.update(1)
    bar.close()
    return shards.write_manifest(root, res, scenes)
