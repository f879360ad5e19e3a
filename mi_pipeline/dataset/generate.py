"""Ground-truth multiview data: randomized rooms rendered into the standard layout (`layout.py`).

Per scene: a random room (`rooms.random_room`), its UV atlas, the baked GT material atlas,
the cameras of the chosen mode (random views, the paper's 5-view schedule, or a fly-through
sequence), and per view the raw path-traced HDR image, the tonemapped sRGB of its denoised
version, the anti-aliased GT basecolor / roughness / metallic buffers and the G-buffers. The
dataset folder's ``dataset.json`` lists the scenes present with their splits, and its
``README.md`` is the dataset card; both are rebuilt from the scene folders after every run.
"""

from __future__ import annotations

import gc
import json
import os
import shlex
import sys
import zlib
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any, Literal

import numpy as np

from mi_pipeline.camera import Camera
from mi_pipeline.dataset.layout import TRANSFORMS, Frame, write_scene_folder
from mi_pipeline.render import mitsuba_scene, pathtrace
from mi_pipeline.render.groundtruth import MaterialAtlas
from mi_pipeline.scene.mesh import Scene

EXTRA = "pip install 'mi_pipeline[ray]'"
INDEX = "dataset.json"
# The layout's version; 3: each frame carries its intrinsics (version 2 wrote the first frame's for
# every frame, which random views, each with its own field of view, do not share).
VERSION = 3


@dataclass(frozen=True)
class DatasetConfig:
    """Render a ground-truth multiview dataset of randomized rooms (resumable, deterministic)."""

    out: Path
    """Dataset folder (created); one sub-folder per scene."""
    scenes: int = 100
    """Number of randomized rooms (scene indices 0..scenes-1)."""
    views_per_scene: int = 8
    """Random views per room (the ``random`` schedule)."""
    schedule: Literal["random", "paper"] = "random"
    """random: views_per_scene random views; paper: the paper's 5-view schedule around a random first view."""
    sequence: int = 0
    """Frames of a smooth fly-through per room (for video / temporal-consistency models); 0: off, else replaces the schedule."""
    res: tuple[int, int] = (256, 256)
    """Image size W H in pixels."""
    seed: int = 0
    """Dataset seed (rooms, materials, lights, cameras, path-tracing noise)."""
    closed: float = 0.5
    """Share of rooms closed by a front wall and a ceiling and lit from inside, as `run` lights a
    user's closed room (the rooms modelling tools write have ceilings); 0: every room open."""
    styled: float = 0.7
    """Share of rooms whose parts keep to materials suited to their categories (matte walls and
    fabrics, metal on fixtures), as rooms described by a prompt do; the rest mix in metals, glossy
    and arbitrary materials anywhere, so appearance rather than category tells them. 0: none."""
    spp: int = pathtrace.FRAME_SPP
    """Path-tracing samples per pixel."""
    denoise: bool = True
    """The sRGB images are OIDN-denoised renders (the HDR EXRs stay raw either way)."""
    oidn: Literal["high", "balanced", "fast"] = "fast"
    """OIDN's filter quality: fast takes about half of high's time per 256² view, for 6% more FLIP error
    (bench/denoise.py --oidn); training inputs vary far more than that from room to room."""
    max_depth: int = pathtrace.MAX_DEPTH
    """Longest light path in bounces."""
    atlas_size: int = 512
    """Side of the GT material atlas in texels."""
    workers: int = 0
    """Local processes (spawn), each rendering whole rooms on one thread of Dr.Jit, OpenBLAS, OpenMP and
    OIDN; 0: one per core; 1: this process alone, on every core (a room's set-up, filtering and
    writing run on one core, so one process per core renders more rooms per second)."""
    ray: str | None = None
    """None for local rendering, else a Ray address ("auto" joins a cluster, "local" starts one); needs the ray extra."""
    webdataset: bool = False
    """Also write WebDataset tar shards of every frame to OUT/webdataset/."""
    progress: bool = True
    """Show a progress bar with ETA."""

    def __post_init__(self) -> None:
        ints = (("scenes", self.scenes, 1), ("views_per_scene", self.views_per_scene, 1), ("sequence", self.sequence, 0),
                ("spp", self.spp, 1), ("max_depth", self.max_depth, 1), ("workers", self.workers, 0),
                ("atlas_size", self.atlas_size, 16))
        for name, value, lo in ints:
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < lo:
                raise ValueError(f"dataset: {name} must be an integer >= {lo}, got {value!r}")
        if self.sequence == 1:
            raise ValueError("dataset: a sequence needs at least 2 frames")
        if len(self.res) != 2 or any(not isinstance(v, (int, np.integer)) or v < 8 for v in self.res):
            raise ValueError(f"dataset: res must be two integers W H >= 8, got {self.res!r}")
        for name, share in (("closed", self.closed), ("styled", self.styled)):
            if not 0.0 <= share <= 1.0:
                raise ValueError(f"dataset: {name} must be a share in [0, 1], got {share!r}")
        if self.schedule not in ("random", "paper"):
            raise ValueError(f"dataset: schedule must be random or paper, got {self.schedule!r}")
        if not str(self.out):
            raise ValueError("dataset: out must be a folder path")

    @property
    def mode(self) -> str:
        """The camera schedule of every room: random, paper or sequence."""
        return "sequence" if self.sequence else self.schedule

    @property
    def frames_per_scene(self) -> int:
        """Views rendered per room."""
        return {"sequence": self.sequence, "paper": 5, "random": self.views_per_scene}[self.mode]


@dataclass
class RenderedScene:
    """Everything one scene folder holds, before it is written (what a worker returns)."""

    index: int
    scene: Scene
    atlas: MaterialAtlas
    frames: list[Frame]
    lighting: dict
    environment: dict[str, np.ndarray]
    parts: list[dict]
    info: dict


def scene_seed(seed: int, index: int) -> int:
    """The room seed of scene ``index`` in the dataset of ``seed``."""
    return int(np.random.default_rng([seed, index]).integers(2**31))


def scene_id(index: int) -> str:
    """The folder name of scene ``index`` ("s0003")."""
    return f"s{index:04d}"


def split_of(index: int) -> str:
    """train / val / test (80 / 10 / 10) from a hash of the scene id (independent of the seed)."""
    h = zlib.crc32(scene_id(index).encode()) % 10
    return "val" if h == 8 else "test" if h == 9 else "train"


def render_frames(scene: Scene, atlas: MaterialAtlas, emitters: dict[str, Any], exposure: float,
                  cams: list[Camera], seeds: list[int], spp: int = pathtrace.FRAME_SPP, denoise: bool = True,
                  max_depth: int = pathtrace.MAX_DEPTH, geometry: Any | None = None,
                  oidn: str = DatasetConfig.oidn) -> list[Frame]:
    """The frames of ``cams`` (one size) of one textured scene.

    ``hdr`` is the raw path-traced radiance (unbiased, for targets that fit radiance); ``rgb``
    the tonemapped display image, denoised when ``denoise``. GT maps are
    :func:`~mi_pipeline.render.groundtruth.view_gt`, the runs' and the benchmark's GT, and 0
    where the pixel centre sees no surface, as the G-buffers are.

    Args:
        scene: the UV-mapped scene. atlas: its material atlas. emitters / exposure: lighting.
        cams: the views. seeds: one path-tracing seed per view.
        spp / denoise / max_depth / oidn: path tracing and denoising (:func:`~mi_pipeline.render.pathtrace.trace`).
        geometry: the Mitsuba scene of ``scene`` alone (no emitters), built when None.
    """
    from mi_pipeline.render.gbuffers import render_gbuffers
    from mi_pipeline.render.groundtruth import gt_sampler, view_gt
    from mi_pipeline.render.lighting import tonemap

    geometry = geometry if geometry is not None else mitsuba_scene.scene(scene)
    lit = mitsuba_scene.scene(scene, mitsuba_scene.principled_bsdf(atlas.basecolor, atlas.roughness, atlas.metallic),
                              emitters)
    gt_lookup = gt_sampler(geometry, atlas)
    frames = []
    for cam, view_seed in zip(cams, seeds):
        traced = pathtrace.trace(lit, cam, spp, view_seed, denoise, max_depth, quality=oidn)
        gb = render_gbuffers(geometry, scene, cam)
        m = gb.mask
        gt = {k: np.where(m if v.ndim == 2 else m[..., None], v, 0.0).astype(np.float32)
              for k, v in view_gt(gt_lookup, cam).items()}
        frames.append(Frame(cam, tonemap(traced.image, exposure), traced.raw, np.where(m, gb.depth, 0.0),
                            np.where(m[..., None], gb.normal, 0.0), gt["basecolor"], gt["roughness"], gt["metallic"],
                            np.where(m, gb.part, 0).astype(np.int32), m))
    return frames


def render_scene(index: int, cfg: DatasetConfig) -> RenderedScene:
    """Render scene ``index`` of the dataset ``cfg`` describes (room, atlas, cameras, frames)."""
    from mi_pipeline import __version__
    from mi_pipeline.atlas.rasterize import rasterize
    from mi_pipeline.dataset.rooms import random_room, schedule_cameras
    from mi_pipeline.materials import LIBRARY
    from mi_pipeline.render import lighting
    from mi_pipeline.render.groundtruth import bake_materials
    from mi_pipeline.scene.unwrap import unwrap

    # Free the previous room's Mitsuba objects (held in reference cycles) first: this room's then get their
    # registry ids back, so its kernels are laid out as an earlier room's of the same structure and reused.
    gc.collect()
    room_seed = scene_seed(cfg.seed, index)
    room = random_room(room_seed, cfg.closed, cfg.styled)
    scene, _ = unwrap(room.scene)
    atlas = bake_materials(rasterize(scene, cfg.atlas_size), room.materials())
    w, h = cfg.res
    geometry = mitsuba_scene.scene(scene)
    cams = schedule_cameras(geometry, scene, cfg.mode, cfg.frames_per_scene, w, h, room_seed)
    # A closed room's exposure comes from its first view, as the render generator's does.
    exposure = room.exposure if room.exposure is not None else lighting.auto_exposure(scene, room.emitters, cams[0])
    frames = render_frames(scene, atlas, room.emitters, exposure, cams,
                           [room_seed + v for v in range(len(cams))], cfg.spp, cfg.denoise, cfg.max_depth, geometry,
                           cfg.oidn)
    emitters, environment = lighting.describe(room.emitters)
    parts = []
    for i, (name, category) in enumerate(zip(scene.part_names, scene.part_categories)):
        a = room.assignments[name]
        mat = LIBRARY[a.material]
        parts.append({"id": i + 1, "name": name, "category": category, "material": a.material,
                      "metallic": float(mat.metallic), "roughness_range": list(mat.roughness),
                      "tint": list(a.tint), "pattern_scale": a.scale})
    info = {"scene_id": scene_id(index), "index": index, "split": split_of(index), "kind": room.kind,
            "lighting": room.lighting, "styled": room.styled, "dataset_seed": cfg.seed, "room_seed": room_seed, "mode": cfg.mode,
            "spp": cfg.spp, "denoised_images": cfg.denoise, "oidn": cfg.oidn, "max_depth": cfg.max_depth,
            "rr_depth": pathtrace.RR_DEPTH,
            "sampler": mitsuba_scene.SAMPLER, "generator": f"mi_pipeline {__version__}"}
    light = {"preset": room.lighting, "exposure": exposure, "emitters": emitters}
    return RenderedScene(index, scene, atlas, frames, light, environment, parts, info)


def _write(root: Path, r: RenderedScene, cfg: DatasetConfig) -> None:
    write_scene_folder(root / scene_id(r.index), r.scene, r.atlas, r.frames, r.lighting, r.environment, r.parts,
                       r.info, cfg.spp, cfg.max_depth)


def _render_and_write(index: int, cfg: DatasetConfig) -> int:
    """Worker entry point: render scene ``index`` and write its folder; returns ``index``."""
    _write(Path(cfg.out), render_scene(index, cfg), cfg)
    return index


# The thread pools that OpenMP, OpenBLAS and OIDN size from the environment when they start.
_ONE_THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "OIDN_NUM_THREADS": "1"}


@contextmanager
def _one_thread_env() -> Iterator[None]:
    """Workers spawned inside start those pools with one thread (where the user set none), as each
    has a core of its own; this process's environment is restored after."""
    unset = [k for k in _ONE_THREAD_ENV if k not in os.environ]
    os.environ.update({k: _ONE_THREAD_ENV[k] for k in unset})
    try:
        yield
    finally:
        for k in unset:
            os.environ.pop(k, None)


def _one_thread() -> None:
    """Worker initializer: Dr.Jit renders on one thread, as each worker has a core of its own."""
    from mi_pipeline import backend

    backend.mitsuba()
    import drjit as dr

    dr.set_thread_count(1)


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ImportError(f"ray is not installed: {EXTRA}") from None
    return ray


def is_complete(folder: Path) -> bool:
    """Whether a scene folder was written whole (its transforms.json, written last, is there)."""
    return (folder / TRANSFORMS).is_file()


def read_index(root: str | Path) -> dict:
    """Parse DIR/dataset.json, raising ValueError (one line) when it is missing or malformed."""
    path = Path(root) / INDEX
    if not path.is_file():
        raise ValueError(f"no dataset at {root}: {path} is missing (make one with `mi-pipeline dataset`)")
    index = json.loads(path.read_text())
    if not isinstance(index.get("scenes"), list):
        raise ValueError(f"{path} is not a dataset index")
    if index.get("version") != VERSION:
        raise ValueError(f"{path}: a version-{index.get('version')} dataset; this mi_pipeline reads and writes version "
                         f"{VERSION} (render it again into a new folder with `mi-pipeline dataset`)")
    return index


def generate_dataset(cfg: DatasetConfig) -> dict:
    """Render the dataset ``cfg`` describes into ``cfg.out``; returns its index (dataset.json).

    Resumable: scenes whose folder is complete are skipped; the index and the card are rebuilt
    from the folders present. A folder holding another layout version is refused. Deterministic: the same config gives the same files.
    """
    from tqdm import tqdm

    rt = _import_ray() if cfg.ray is not None else None
    root = Path(cfg.out)
    if (root / INDEX).is_file():
        read_index(root)  # refuses a folder of another layout version
    root.mkdir(parents=True, exist_ok=True)
    todo = [i for i in range(cfg.scenes) if not is_complete(root / scene_id(i))]
    bar = tqdm(total=cfg.scenes, initial=cfg.scenes - len(todo), desc="dataset scenes", unit="scene",
               disable=not cfg.progress, file=sys.stderr)
    if rt is not None:
        connected = rt.is_initialized()
        if not connected:
            rt.init(address=None if cfg.ray == "local" else cfg.ray)
        try:
            task = rt.remote(render_scene)
            pending = {task.remote(i, cfg): i for i in todo}
            while pending:
                ready, _ = rt.wait(list(pending), num_returns=1)
                pending.pop(ready[0])
                _write(root, rt.get(ready[0]), cfg)
                bar.update(1)
        finally:
            # Leave a connection made by the caller alone; drop (or stop, for "local") our own.
            if not connected:
                rt.shutdown()
    elif (workers := cfg.workers or os.cpu_count() or 1) == 1 or len(todo) <= 1:
        for i in todo:
            _render_and_write(i, cfg)
            bar.update(1)
    else:
        with _one_thread_env(), ProcessPoolExecutor(min(workers, len(todo)), mp_context=get_context("spawn"),
                                                    initializer=_one_thread) as pool:
            for f in as_completed([pool.submit(_render_and_write, i, cfg) for i in todo]):
                f.result()
                bar.update(1)
    bar.close()
    index = write_index(root, cfg)
    if cfg.webdataset:
        from mi_pipeline.dataset.webdataset import write_webdataset

        write_webdataset(root)
    return index


def write_index(root: Path, cfg: DatasetConfig) -> dict:
    """Rebuild ROOT/dataset.json and ROOT/README.md (the card) from the complete scene folders of ``cfg``'s indices."""
    scenes = []
    for i in range(cfg.scenes):
        folder = root / scene_id(i)
        if is_complete(folder):
            doc = json.loads((folder / TRANSFORMS).read_text())
            meta = doc["mi_pipeline"]
            scenes.append({"id": scene_id(i), "split": meta["split"], "frames": len(doc["frames"]),
                           "kind": meta["kind"], "lighting": meta["lighting"], "styled": bool(meta.get("styled"))})
    config = {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()
              if k not in ("out", "workers", "ray", "progress")}
    index = {"version": VERSION, "layout": "mi_pipeline multiview (nerfstudio transforms.json per scene)",
             "mode": cfg.mode, "res": list(cfg.res), "config": config, "scenes": scenes}
    text = json.dumps(index, indent=1)
    tmp = root / (INDEX + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, root / INDEX)
    (root / "README.md").write_text(dataset_card(index, cfg))
    return json.loads(text)


def dataset_card(index: dict, cfg: DatasetConfig) -> str:
    """The dataset card (Markdown): content, conventions, splits, seeds, licence, the command that made it."""
    from mi_pipeline.dataset.layout import CONVENTIONS, FRAME_FILES

    splits = {s: [x for x in index["scenes"] if x["split"] == s] for s in ("train", "val", "test")}
    kinds: dict[str, int] = {}
    lights: dict[str, int] = {}
    for s in index["scenes"]:
        kinds[s["kind"]] = kinds.get(s["kind"], 0) + 1
        lights[s["lighting"]] = lights.get(s["lighting"], 0) + 1
    args = ["mi-pipeline", "dataset", "--out", str(cfg.out), "--scenes", str(cfg.scenes)]
    if cfg.mode == "random":
        args += ["--views-per-scene", str(cfg.views_per_scene)]
    elif cfg.mode == "paper":
        args += ["--schedule", "paper"]
    else:
        args += ["--sequence", str(cfg.sequence)]
    args += ["--res", *map(str, cfg.res), "--seed", str(cfg.seed), "--closed", str(cfg.closed),
             "--styled", str(cfg.styled), "--spp", str(cfg.spp),
             "--max-depth", str(cfg.max_depth), "--atlas-size", str(cfg.atlas_size)]
    args += ["--oidn", cfg.oidn] if cfg.denoise else ["--no-denoise"]
    args += ["--webdataset"] if cfg.webdataset else []
    w, h = cfg.res
    lines = [
        "# Ground-truth SVBRDF multiview dataset (mi_pipeline)", "",
        f"{len(index['scenes'])} procedural rooms, {sum(s['frames'] for s in index['scenes'])} frames of {w}x{h} "
        f"pixels, camera mode `{cfg.mode}` ({cfg.frames_per_scene} frames per room).", "",
        "Made by:", "", "```", shlex.join(args), "```", "",
        "## Content", "",
        f"- Room types: {', '.join(f'{k} {v}' for k, v in sorted(kinds.items()))}.",
        f"- Lighting: {', '.join(f'{k} {v}' for k, v in sorted(lights.items()))} (`room`: an area light and two"
        " point lamps at random places and strengths; `envmap`: a procedural sky with a random sun; `interior`: a room"
        " closed by a front wall and a ceiling, lit by a ceiling panel and lamps in its free space at random"
        " strengths, exposed from its first view).",
        f"- Materials: mi_pipeline's procedural PBR library (random material per part, tints, pattern scales); "
        f"{sum(s['styled'] for s in index['scenes'])} of {len(index['scenes'])} rooms styled (each part a material suited to its"
        " category), the others with metals, glossy and arbitrary materials on any part.",
        f"- Path tracing: Mitsuba 3 `path`, {cfg.spp} spp ({mitsuba_scene.SAMPLER} pixel samples), max depth "
        f"{cfg.max_depth}, Russian roulette from bounce {pathtrace.RR_DEPTH}; images "
        f"{f'denoised with Intel Open Image Denoise ({cfg.oidn} filter)' if cfg.denoise else 'raw'}, HDR EXRs raw.", "",
        "## Layout", "",
        "`<scene_id>/transforms.json` (nerfstudio), `scene.glb` (GT textures), `scene.xml` (Mitsuba, with the"
        " lighting), `parts.json`, `lighting.json`, and per frame:", "",
        *[f"- `{key}`: `{folder}/NN{suffix}`" for key, (folder, suffix) in FRAME_FILES.items()], "",
        "## Conventions", "", *[f"- {k}: {v}" for k, v in CONVENTIONS.items()],
        "- Mitsuba's camera frame (+x left, +y up, +z forward) is the OpenGL one with x and z negated.", "",
        "## Splits", "",
        "By room (never by view), from a hash of the scene id: " +
        ", ".join(f"{k} {len(v)}" for k, v in splits.items()) + ". `dataset.json` lists every scene with its split.", "",
        "## Seeds", "",
        f"Dataset seed {cfg.seed}; each room's seed is in its `transforms.json` (`mi_pipeline.room_seed`)."
        " The same command gives the same files.", "",
        "## Licence", "",
        "MIT, as mi_pipeline: geometry, materials and lighting are all procedural, generated by its code;"
        " no third-party assets.", "",
    ]
    return "\n".join(lines)
