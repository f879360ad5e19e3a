"""Randomized procedural rooms for ground-truth training data.

A room sample is one of the shipped procedural scenes (random type and seed) with random
library materials per part (random tints and pattern scales, metals included; in a share of
the rooms only materials suited to each part's category, as a prompt would give), random
lighting (the ``room`` preset with moved, rescaled lamps, or a sky with a random sun) and
random cameras (jittered first views, orbits around the room's target, and in-room views
looking at furniture), never inside geometry. A share of the rooms is closed (a front wall
and a ceiling, :func:`close_room`) and lit from inside as ``run`` lights a user's closed
room (:func:`~mi_pipeline.render.lighting.interior`, rescaled at random, auto exposure):
the rooms modelling tools write have ceilings. Everything follows from one integer seed.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mi_pipeline import backend
from mi_pipeline.camera import Camera, fly_through, look_at, paper_schedule
from mi_pipeline.materials import LIBRARY, assign
from mi_pipeline.materials.prompt import Assignment
from mi_pipeline.materials.vocab import SUITED
from mi_pipeline.render import lighting
from mi_pipeline.render.freespace import FreeSpace
from mi_pipeline.render.gbuffers import render_gbuffers
from mi_pipeline.render.groundtruth import MaterialFn
from mi_pipeline.scene.mesh import Scene
from mi_pipeline.scene.procedural import ROOM_HALF, SCENES, closure

ROOM_TYPES = tuple(sorted(SCENES))
METALS = tuple(sorted(n for n, m in LIBRARY.items() if m.metallic >= 0.5))
GLOSSY = tuple(sorted(n for n, m in LIBRARY.items() if m.metallic < 0.5 and m.roughness[1] <= 0.45))
# An unstyled object or furniture part is a glossy dielectric as often as a metal: with glossy parts rarer than
# metal ones (3/20 against 1/4), the part metal head learned "bright and glossy" as metal and called a
# kitchen's white lacquered cabinets metal (model card).
GLOSSY_SHARE = 0.25
SHELL_CATEGORIES = ("floor", "wall", "ceiling")


@dataclass
class Room:
    """One randomized room.

    Attributes:
        scene: the procedural scene (without UVs).
        kind: its room type (a key of SCENES).
        assignments: part name -> material assignment.
        material_seed: the seed passed to every material's evaluation.
        lighting: "room", "envmap" or "interior" (a closed room lit from inside).
        emitters: Mitsuba emitter dicts.
        exposure: the tonemap exposure shared by all views of the room; None: choose it
            from the first view (:func:`~mi_pipeline.render.lighting.auto_exposure`).
        styled: whether its materials keep to their categories (:func:`random_assignments`).
    """

    scene: Scene
    kind: str
    assignments: dict[str, Assignment]
    material_seed: int
    lighting: str
    emitters: dict[str, Any]
    exposure: float | None
    styled: bool = False

    def materials(self) -> dict[int, MaterialFn]:
        """Part id (index + 1) -> material function, for ``bake_materials``."""
        out: dict[int, MaterialFn] = {}
        for i, name in enumerate(self.scene.part_names):
            a = self.assignments[name]
            mat = LIBRARY[a.material]

            def fn(p: np.ndarray, n: np.ndarray, mat=mat, a=a) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
                return mat.evaluate(p, n, self.material_seed, np.asarray(a.tint), a.scale)

            out[i + 1] = fn
        return out

    def info(self) -> dict:
        """JSON-able description (room type, lighting, materials)."""
        return {"kind": self.kind, "lighting": self.lighting, "exposure": self.exposure, "styled": self.styled,
                "materials": {k: v.material for k, v in self.assignments.items()}}


def random_assignments(parts: list[tuple[str, str]], rng: np.random.Generator,
                       styled: bool = False) -> dict[str, Assignment]:
    """A seeded coherent style, then per part a chance of another material, random tints and scales.

    Unstyled, the draws favour what a predictor learns least from a coherent style alone: an
    object or furniture part becomes a metal with probability 1/4 (a floor, wall or ceiling
    1/50), a glossy dielectric (roughness at most 0.45) with 1/4, anything in the library
    with 1/10, another material suited to its category with 1/5. Styled, a part only changes
    to another material suited to its category (probability 3/10), as in a room described by
    a prompt: matte walls and fabrics, metal where fixtures and appliances have it.
    """
    base = assign("", parts, int(rng.integers(2**31)))
    names = sorted(LIBRARY)
    out = {}
    for name, cat in parts:
        a = base[name]
        material, u = a.material, rng.random()
        metal = 0.02 if cat in SHELL_CATEGORIES else 0.25
        if styled:
            if u < 0.3:
                options = SUITED.get(cat, names)
                material = options[int(rng.integers(len(options)))]
        elif u < metal:
            material = METALS[int(rng.integers(len(METALS)))]
        elif u < metal + GLOSSY_SHARE:
            material = GLOSSY[int(rng.integers(len(GLOSSY)))]
        elif u < metal + GLOSSY_SHARE + 0.1:
            material = names[int(rng.integers(len(names)))]
        elif u < metal + GLOSSY_SHARE + 0.3:
            options = SUITED.get(cat, names)
            material = options[int(rng.integers(len(options)))]
        tint = np.asarray(a.tint) * np.exp(rng.normal(0.0, 0.2, 3) + rng.normal(0.0, 0.25))
        scale = a.scale * float(np.exp(rng.uniform(-0.5, 0.5)))
        out[name] = Assignment(material, tuple(float(t) for t in np.clip(tint, 0.05, 5.0)), scale)
    return out


def random_lighting(bbox_min: np.ndarray, bbox_max: np.ndarray, rng: np.random.Generator) -> tuple[str, dict[str, Any], float]:
    """(preset name, emitters, exposure): room lamps at random places and strengths, or a sky
    with a random sun direction and strength."""
    lo, hi = np.asarray(bbox_min, float), np.asarray(bbox_max, float)
    if rng.random() < 0.6:
        emitters, exposure = lighting.preset("room", lo, hi)
        s = float(np.exp(rng.uniform(-0.5, 0.6)))
        value = emitters["ceiling"]["emitter"]["radiance"]["value"]
        emitters["ceiling"]["emitter"]["radiance"]["value"] = [v * s for v in value]
        for k in ("lamp_a", "lamp_b"):
            pos = rng.uniform([lo[0] + 0.4, 0.6, lo[2] + 0.4], [hi[0] - 0.4, min(2.0, hi[1] - 0.4), hi[2] - 0.4])
            emitters[k]["position"] = [float(x) for x in pos]
            color = np.clip(1.0 + rng.normal(0.0, 0.12, 3), 0.6, 1.4)
            emitters[k]["intensity"]["value"] = [float(c) for c in color * 2.6 * np.exp(rng.uniform(-0.7, 0.7))]
        return "room", emitters, exposure
    mi = backend.mitsuba()
    sky = lighting.sky(256, float(rng.uniform(25.0, 75.0)), float(rng.uniform(-60.0, 60.0)))
    strength = np.float32(np.exp(rng.uniform(-0.4, 0.5)))
    # The strength goes into the image, not the envmap's scale: Mitsuba compiles its scale into the
    # kernels, so each room's sky would compile a path tracer of its own (0.45-0.57 s a room).
    return "envmap", {"sky": {"type": "envmap", "bitmap": mi.Bitmap(sky * strength), "scale": 1.0}}, 1.0


def close_room(scene: Scene) -> Scene:
    """A procedural room closed on its open sides: a front wall (joining ``walls``) and a
    ceiling slab (a new ``ceiling`` part), with the first view moved in behind the front wall
    at eye height (1.6 m), looking at the same target."""
    front, ceiling = closure()
    added = [(scene.part_names.index("walls"), front), (len(scene.part_names), ceiling)]
    verts, faces, parts, normals = [scene.vertices], [scene.faces], [scene.face_part], [scene.normals]
    offset = len(scene.vertices)
    for part, (v, f, n) in added:
        verts.append(v)
        faces.append(np.asarray(f) + offset)
        parts.append(np.full(len(f), part))
        normals.append(n)
        offset += len(v)
    first = scene.first_view
    view = look_at(np.array([first.origin[0], 1.6, ROOM_HALF - 0.35]), scene.target, fov_x_deg=first.fov_x_deg,
                   width=first.width, height=first.height, name=first.name)
    return replace(scene, vertices=np.concatenate(verts), faces=np.concatenate(faces), face_part=np.concatenate(parts),
                   normals=None if scene.normals is None else np.concatenate(normals),
                   part_names=[*scene.part_names, "ceiling"], part_categories=[*scene.part_categories, "ceiling"],
                   first_view=view)


def interior_lighting(scene: Scene, rng: np.random.Generator) -> dict[str, Any]:
    """The interior lights ``run`` gives a closed room (a ceiling panel and lamps in free
    space), the panel and each lamp rescaled and tinted at random."""
    emitters = lighting.interior(FreeSpace(scene))
    panel = emitters["ceiling"]["emitter"]["radiance"]
    panel["value"] = [v * float(np.exp(rng.uniform(-0.5, 0.6))) for v in panel["value"]]
    for name, em in emitters.items():
        if name.startswith("lamp_"):
            color = np.clip(1.0 + rng.normal(0.0, 0.12, 3), 0.6, 1.4) * np.exp(rng.uniform(-0.7, 0.7))
            em["intensity"]["value"] = [float(v * c) for v, c in zip(em["intensity"]["value"], color)]
    return emitters


def random_room(seed: int, closed: float = 0.0, styled: float = 0.0) -> Room:
    """The randomized room of ``seed`` (type, geometry seed, materials, lighting), closed and
    lit from inside with probability ``closed``, its materials styled (see
    :func:`random_assignments`) with probability ``styled``; both drawn from streams of their
    own, so 0 gives the open, unstyled rooms of before."""
    rng = np.random.default_rng([seed, 0x5CE2E])
    kind = ROOM_TYPES[int(rng.integers(len(ROOM_TYPES)))]
    scene = SCENES[kind](int(rng.integers(2**31)))
    shut = closed > 0 and np.random.default_rng([seed, 0xC105ED]).random() < closed
    style = styled > 0 and np.random.default_rng([seed, 0x57E1ED]).random() < styled
    scene = close_room(scene) if shut else scene
    parts = list(zip(scene.part_names, scene.part_categories))
    assignments = random_assignments(parts, rng, style)
    if shut:
        name, emitters, exposure = "interior", interior_lighting(scene, rng), None
    else:
        name, emitters, exposure = random_lighting(*scene.bbox, rng)
    return Room(scene, kind, assignments, int(rng.integers(2**31)), name, emitters, exposure, style)


def _propose(scene: Scene, k: int, width: int, height: int, rng: np.random.Generator) -> Camera:
    """One candidate camera: k % 3 picks a jittered first view, an orbit or an in-room view."""
    first, target = scene.first_view, np.asarray(scene.target, float)
    fov = float(rng.uniform(50.0, 75.0))
    mode = k % 3
    if mode == 0:
        o = first.origin + rng.normal(0.0, [0.45, 0.2, 0.4])
        t = target + rng.normal(0.0, 0.25, 3)
        return look_at(o, t, fov_x_deg=fov, width=width, height=height)
    if mode == 1:
        cams = paper_schedule(first, target, float(rng.uniform(5.0, 40.0)), float(rng.uniform(5.0, 30.0)))
        c = cams[1 + int(rng.integers(4))]
        return look_at(c.origin, target + rng.normal(0.0, 0.15, 3), fov_x_deg=fov, width=width, height=height)
    lo, hi = scene.bbox
    o = rng.uniform([lo[0] + 0.4, 0.8, lo[2] + 0.6], [hi[0] - 0.4, min(2.1, hi[1] - 0.3), hi[2] + 0.8])
    furniture = [i for i, c in enumerate(scene.part_categories) if c not in ("floor", "wall", "ceiling")]
    part = furniture[int(rng.integers(len(furniture)))] if furniture else int(rng.integers(len(scene.part_names)))
    verts = scene.vertices[scene.faces[scene.face_part == part].ravel()]
    t = verts[int(rng.integers(len(verts)))]
    return look_at(o, t, fov_x_deg=fov, width=width, height=height)


def random_cameras(mi_scene: Any, scene: Scene, n: int, width: int, height: int, seed: int,
                   max_tries: int = 40, space: FreeSpace | None = None) -> list[Camera]:
    """``n`` valid random cameras named "00".."NN" of ``width`` x ``height`` pixels.

    A candidate is kept when its centre is not inside geometry (in a closed room: inside
    the room's free space), at least 60% of its pixels
    see a surface, and its median depth is over 0.5 m (not pressed against a wall).
    ``mi_scene`` holds the scene's geometry (no emitter shapes); ``space`` is its
    :class:`FreeSpace` (built when None).
    """
    space = space if space is not None else FreeSpace(scene, mi_scene)
    inside = space.enclosure_test
    rng = np.random.default_rng([seed, 0xCA3])
    cams: list[Camera] = []
    k = 0
    while len(cams) < n:
        for _ in range(max_tries):
            try:
                cam = _propose(scene, k, 32, 32, rng)
            except ValueError:  # a degenerate look_at
                continue
            if space.inside_solid(cam.origin) or (inside is not None and not inside(cam.origin[None])[0]):
                continue
            depth = render_gbuffers(mi_scene, scene, cam).depth
            if (depth > 0).mean() >= 0.6 and np.median(depth[depth > 0]) > 0.5:
                break
        else:
            raise ValueError(f"no valid camera found in {max_tries} tries for view {len(cams)} of {scene.name}")
        cams.append(Camera(cam.to_world, cam.fov_x_deg, width, height, f"{len(cams):02d}"))
        k += 1
    return cams


def schedule_cameras(mi_scene: Any, scene: Scene, schedule: str, n: int, width: int, height: int,
                     seed: int) -> list[Camera]:
    """The cameras of one room for a dataset mode, ``width`` x ``height`` pixels.

    ``random``: ``n`` :func:`random_cameras`. ``paper``: a random first view, then the paper's
    schedule (:func:`~mi_pipeline.camera.paper_schedule`, 25 degrees) around the point it looks
    at. ``sequence``: a smooth fly-through (:func:`~mi_pipeline.camera.fly_through`) of ``n``
    frames named "000".. around a random first view's target. Paper and sequence views keep
    their centres in free space.
    """
    space = FreeSpace(scene, mi_scene)
    if schedule == "random":
        return random_cameras(mi_scene, scene, n, width, height, seed, space=space)
    first = random_cameras(mi_scene, scene, 1, width, height, seed, space=space)[0]
    # The target is the surface point under the first view's centre pixel.
    probe = first.with_size(33, 33)
    depth = render_gbuffers(mi_scene, scene, probe).depth[16, 16]
    target = probe.unproject(np.array([16.5, 16.5]), depth if depth > 0 else 2.0)

    def free(points: np.ndarray) -> np.ndarray:
        return space.free(points, margin=0.1)

    if schedule == "paper":
        return paper_schedule(first, target, free=free)
    if schedule == "sequence":
        return fly_through(first, target, n, free=free)
    raise ValueError(f"unknown camera schedule '{schedule}' (have: random, paper, sequence)")


def to_camera_space(normal_world: np.ndarray, cam: Camera) -> np.ndarray:
    """(..., 3) world vectors -> camera frame (+x left, +y up, +z forward): R^T n."""
    return np.asarray(normal_world, np.float32) @ cam.to_world[:3, :3].astype(np.float32)

