"""Bring a loaded file into the project's frame: Y up, meters, no degenerate or duplicate faces, a room's shell in parts.

Each step returns what it changed as a one-line note for the user.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mi_pipeline.camera import Camera
from mi_pipeline.scene.mesh import Scene
from mi_pipeline.scene.obj import UNIT_METRES

AXES = ("y", "z")  # the up axes a file may have
UP_CHOICES = ("auto", *AXES)
# Cameras stand upright when their mean up vector's vertical component is at least this (people
# hold cameras within about 35 degrees of upright; a mean over a few tilted views stays above it).
UPRIGHT = 0.8
# Z up (x, y, z) -> Y up (x, z, -y): a rotation of -90 degrees about X, as Blender's glTF exporter does.
_Z_TO_Y = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def _transform(scene: Scene, cameras: list[Camera], m: np.ndarray) -> tuple[Scene, list[Camera]]:
    """``scene`` and ``cameras`` under the linear map ``m`` (3, 3): a rotation times a uniform scale."""
    rot = m / np.cbrt(np.linalg.det(m))
    normals = None if scene.normals is None else scene.normals @ rot.T
    return replace(scene, vertices=scene.vertices @ m.T, normals=normals), _transform_cameras(cameras, m)


def _transform_cameras(cameras: list[Camera], m: np.ndarray) -> list[Camera]:
    """``cameras`` under the linear map ``m`` (3, 3): a rotation times a uniform scale."""
    rot = m / np.cbrt(np.linalg.det(m))
    moved = []
    for c in cameras:
        w = c.to_world.copy()
        w[:3, :3] = rot @ w[:3, :3]
        w[:3, 3] = m @ w[:3, 3]
        moved.append(replace(c, to_world=w))
    return moved


def resting_parts(scene: Scene) -> dict[str, int]:
    """How many parts (enclosing shells aside) rest on something along Y and along Z: {"y": n, "z": n}.

    A part rests when it starts at the one level near the scene's lowest coordinate where most
    parts start (the floor), or on top of another part: its minimum within 1 % of the span of
    the other's maximum, its centre over the other's footprint and its footprint no larger (a
    basin on a vanity top, a lamp on a nightstand). Furniture stands on the floor and things
    stand on furniture, so the up axis is the one with the most; a bathroom's wall-hung
    furniture leaves few parts on the floor, but what stands on it still counts.
    """
    lo, hi = scene.bbox
    span = np.maximum(hi - lo, 1e-9)
    boxes = [b for b in _bounds(scene) if b is not None and not np.all(b[1] - b[0] >= 0.9 * span)]
    if not boxes:
        return {"y": 0, "z": 0}
    mins, maxs = np.array([b[0] for b in boxes]), np.array([b[1] for b in boxes])
    resting = {}
    for axis, name in ((1, "y"), (2, "z")):
        tol = 0.01 * span[axis]
        m = mins[:, axis]
        # The level in the lowest fifth where most parts start (a floor slab may lie below it).
        levels = m[m <= lo[axis] + 0.2 * span[axis]]
        floor = max(levels, key=lambda c: int(np.sum(np.abs(m - c) <= tol)), default=np.inf)
        across = [a for a in range(3) if a != axis]
        centre = 0.5 * (mins + maxs)[:, across]
        area = np.prod((maxs - mins)[:, across], axis=1)
        stands = np.abs(m - floor) <= tol
        for i in np.flatnonzero(~stands):  # one row at a time: files may hold thousands of parts
            under = ((np.abs(m[i] - maxs[:, axis]) <= tol) & (area[i] <= area)
                     & np.all((centre[i] >= mins[:, across]) & (centre[i] <= maxs[:, across]), axis=1))
            under[i] = False
            stands[i] = under.any()
        resting[name] = int(stands.sum())
    return resting


def named_facing(scene: Scene) -> dict[str, float]:
    """The share of the area of the parts named as floors or ceilings whose faces look along Y
    and along Z (|n| > 0.9 on that axis): {"y": share, "z": share}, zeros without such parts."""
    faces = np.isin(scene.face_part, [p for p, c in enumerate(scene.part_categories) if c in ("floor", "ceiling")])
    normals, areas = np.abs(scene.face_normals()[faces]), scene.face_areas()[faces]
    total = max(float(areas.sum()), 1e-12)
    return {name: float(areas[normals[:, axis] > 0.9].sum()) / total for axis, name in ((1, "y"), (2, "z"))}


def choose_up(scene: Scene, up: str) -> tuple[str, str | None]:
    """The up axis to load ``scene`` with ('y' or 'z') for the option ``up``, and a note or None.

    The evidence, first that which decides: the parts named as floors or ceilings, when 3/4 of
    their area faces one axis (:func:`named_facing`: a Rhino glTF written without its Z-to-Y
    mapping is Z up whatever glTF says); else the parts resting on something, when at least 3
    and twice as many rest along one axis as along the other (:func:`resting_parts`).
    ``up`` 'auto': Z when the evidence says so, else Y; the note says when a file is turned, and
    when more parts rest along Z than along Y but not clearly so (Y is kept).
    'y' / 'z': as given, with a note naming the other option when the evidence says otherwise.
    """
    if up not in UP_CHOICES:
        raise ValueError(f"unknown up axis {up!r} (use one of {', '.join(UP_CHOICES)})")
    facing = named_facing(scene)
    clear = next((a for a in AXES if facing[a] >= 0.75), None)
    leaning = False  # more parts rest along Z than along Y, not clearly
    if clear is not None:
        evidence = f"its parts named floor or ceiling face {clear.upper()}"
    else:
        n = resting_parts(scene)
        clear = next((a for a, b in (("y", "z"), ("z", "y")) if n[a] >= 3 and n[a] >= 2 * n[b]), None)
        evidence, leaning = f"{n['z']} parts rest on something along Z and {n['y']} along Y", n["z"] > n["y"]
    if up == "auto":
        if clear == "z":
            return "z", f"{evidence}: taken as Z-up and turned to Y up (pass --views.up y to keep its axes)"
        if clear is None and leaning:
            return "y", f"{evidence}: too close to call, kept Y up (pass --views.up z if the file is Z-up)"
        return "y", None
    if clear is not None and clear != up:
        return up, f"{evidence}: the file looks {clear.upper()}-up; pass --views.up {clear} if it is"
    return up, None


def orient(scene: Scene, cameras: list[Camera], up: str) -> tuple[Scene, list[Camera]]:
    """Rotate a file whose up axis is ``up`` ('y' or 'z') to Y up."""
    if up not in AXES:
        raise ValueError(f"unknown up axis {up!r} (use one of {', '.join(AXES)})")
    return (scene, cameras) if up == "y" else _transform(scene, cameras, _Z_TO_Y)


def upright_cameras(cameras: list[Camera], bbox: tuple[np.ndarray, np.ndarray]) -> tuple[list[Camera], str | None]:
    """``cameras`` given beside a file, turned to Y up when they were written with another up axis
    than the file's, and a note; ``bbox`` (min (3,), max (3,)) is the file's, in metres, Y up.

    A Blender add-on writes cameras in Blender's Z-up world, while Blender's glTF and OBJ exports
    turn the room to Y up. Of the cameras as they are and turned as that export turns (or back),
    the way that puts the most cameras inside the scene's bounding box wins, then the most upright
    (people hold cameras upright: the mean camera up is the world's); a turn must leave the cameras
    standing upright (mean up's Y at least :data:`UPRIGHT`).
    """
    if not cameras:
        return cameras, None
    lo, hi = bbox
    turns = [(np.eye(3), None),
             (_Z_TO_Y, "the cameras stand along Z and the scene along Y (a Z-up camera file beside a Y-up "
                       "export, as Blender's add-ons write them beside its glTF and OBJ): cameras turned to Y up"),
             (_Z_TO_Y.T, "the cameras stand along -Z once the scene is turned to Y up (a Y-up camera file "
                         "beside a Z-up scene): cameras turned back to Y up")]

    def score(moved: list[Camera]) -> tuple[int, float]:
        """(cameras inside the bounding box, mean up's Y) of ``moved``."""
        inside = sum(bool(np.all((c.origin >= lo) & (c.origin <= hi))) for c in moved)
        return inside, float(np.mean([c.up[1] for c in moved]))

    moved = [_transform_cameras(cameras, m) for m, _ in turns]
    scores = [score(m) for m in moved]
    best = max(range(len(turns)), key=lambda i: scores[i])
    if best == 0 or scores[best][1] < UPRIGHT:
        return cameras, None
    return moved[best], turns[best][1]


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


def rescale(scene: Scene, cameras: list[Camera], scale: float | None,
            stated: str | float | None = None) -> tuple[Scene, list[Camera], str | None]:
    """Scale to meters by ``scale``, else by the unit the file ``stated`` (a name of
    :data:`~mi_pipeline.scene.obj.UNIT_METRES`, or meters per unit as USD states them), else by
    :func:`unit_scale`; returns a note when it scaled."""
    lo, hi = scene.bbox
    extent = float(np.max(hi - lo))
    if scale is not None:
        if not (np.isfinite(scale) and scale > 0):
            raise ValueError(f"scale must be a positive number, got {scale}")
        factor, note = float(scale), None
    elif stated is not None:
        factor = float(stated) if isinstance(stated, float) else UNIT_METRES[stated]
        said = f"{factor:g} meters per unit" if isinstance(stated, float) else f"its units are {stated}"
        note = None if factor == 1.0 else (f"the file states {said}: scaled by {factor:g} to meters "
                                           "(pass --scale 1 to keep the file's units)")
    else:
        factor, unit = unit_scale(extent)
        note = None if unit is None else (f"the scene is {extent:.0f} units across: taken as {unit}, "
                                          f"scaled by {factor:g} to meters (pass --scale 1 to keep the file's units)")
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


def _bounds(scene: Scene) -> list[tuple[np.ndarray, np.ndarray] | None]:
    """Per part, the (3,) min and max of its vertices (None for a part without faces)."""
    out = []
    for p in range(len(scene.part_names)):
        v = scene.vertices[np.unique(scene.faces[scene.face_part == p])]
        out.append((v.min(axis=0), v.max(axis=0)) if len(v) else None)
    return out


def split_shell(scene: Scene, cover: float = 0.9, band: float = 0.05) -> tuple[Scene, str | None]:
    """Split a part that encloses the scene (one "Room" object) into floor, walls and ceiling parts.

    A modelling tool's room is often a single scaled cube: as one part, the prompt could
    not give its floor and its walls different materials. A part is the shell when its
    bounds hold the centres of ``cover`` of the other parts (a rug poking through a wall
    does not stop it), span half the scene along every axis, another part's bounds lie
    inside them horizontally, and its horizontal faces in the lowest ``band`` of its height
    cover half its footprint; those become ``<name>_floor``, the horizontal faces in its
    highest band ``<name>_ceiling``, the rest ``<name>_walls``. Face orientation is taken
    without its sign (winding does not matter). Returns the scene (unchanged when no part
    is a shell) and a note.
    """
    lo, hi = scene.bbox
    extent = np.maximum(hi - lo, 1e-9)
    normals_y = np.abs(scene.face_normals()[:, 1])
    centre_y = scene.vertices[scene.faces].mean(axis=1)[:, 1]
    areas = scene.face_areas()
    bounds = _bounds(scene)
    face_part = scene.face_part.copy()
    names, cats = list(scene.part_names), list(scene.part_categories)
    split = []
    for p, name in enumerate(scene.part_names):
        others = [b for q, b in enumerate(bounds) if q != p and b is not None]
        if bounds[p] is None or not others:
            continue
        plo, phi = bounds[p]
        size = np.maximum(phi - plo, 1e-9)
        centres = np.array([0.5 * (a + b) for a, b in others])
        held = np.all((centres >= plo) & (centres <= phi), axis=1).mean()
        if held < cover or np.any(size < 0.5 * extent):
            continue
        faces = face_part == p
        flat = normals_y > 0.9
        floor = faces & flat & (centre_y < plo[1] + band * size[1])
        ceiling = faces & flat & (centre_y > phi[1] - band * size[1])
        # A floor spans most of the footprint (a wall slab's bottom strip does not), and a room
        # holds something: another part whose bounds lie inside it (a box's faces sit on its bounds).
        inner_lo, inner_hi = plo + band * size, phi - band * size
        holds = any(np.all(a[[0, 2]] > inner_lo[[0, 2]]) and np.all(b[[0, 2]] < inner_hi[[0, 2]]) for a, b in others)
        if areas[floor].sum() < 0.5 * size[0] * size[2] or not (faces & ~floor & ~ceiling).any() or not holds:
            continue
        names[p], cats[p] = f"{name}_walls", "wall"
        for mask, suffix, cat in ((floor, "floor", "floor"), (ceiling, "ceiling", "ceiling")):
            if mask.any():
                face_part[mask] = len(names)
                names.append(f"{name}_{suffix}")
                cats.append(cat)
        split.append(name)
    if not split:
        return scene, None
    note = f"the enclosing part {', '.join(split)} split into floor, walls and ceiling parts"
    return replace(scene, face_part=face_part, part_names=names, part_categories=cats), note


def shell_categories(scene: Scene, band: float = 0.05, room_m: float = 2.0) -> tuple[Scene, str | None]:
    """Call the room's floor, walls and ceiling so where their names say nothing.

    A tool's own names (SketchUp's "Color_A06", "FrontColor") leave a room's shell parts in
    category "object", out of reach of a prompt's "white walls". In a room-sized scene (every
    side at least ``room_m`` metres), an "object" part is a **wall** when 90 % of its area is
    vertical faces (|n_y| < 0.1) within ``band`` of the scene's horizontal bounds and it spans
    80 % of the scene's height; a **floor** / **ceiling** when 90 % of its area lies in the
    lowest / highest ``band`` of the height and its horizontal faces cover half the footprint.
    Winding does not matter. Returns the scene (unchanged when no part moved) and a note.
    """
    lo, hi = scene.bbox
    extent = hi - lo
    if np.any(extent < room_m):
        return scene, None
    centres = scene.vertices[scene.faces].mean(axis=1)
    ny = np.abs(scene.face_normals()[:, 1])
    areas = scene.face_areas()
    near_side = np.zeros(len(centres), bool)
    for axis in (0, 2):
        near_side |= np.minimum(centres[:, axis] - lo[axis], hi[axis] - centres[:, axis]) < band * extent[axis]
    low, high = centres[:, 1] < lo[1] + band * extent[1], centres[:, 1] > hi[1] - band * extent[1]
    footprint = extent[0] * extent[2]
    cats, moved = list(scene.part_categories), []
    for p, name in enumerate(scene.part_names):
        faces = scene.face_part == p
        total = areas[faces].sum()
        if scene.part_categories[p] != "object" or total <= 0:
            continue
        ys = scene.vertices[np.unique(scene.faces[faces]), 1]
        if areas[faces & (ny < 0.1) & near_side].sum() >= 0.9 * total and np.ptp(ys) >= 0.8 * extent[1]:
            cats[p] = "wall"
        for mask, cat in ((low, "floor"), (high, "ceiling")):
            if areas[faces & mask].sum() >= 0.9 * total and areas[faces & mask & (ny > 0.9)].sum() >= 0.5 * footprint:
                cats[p] = cat
        if cats[p] != "object":
            moved.append(f"{name} as {cats[p]}")
    if not moved:
        return scene, None
    return replace(scene, part_categories=cats), f"parts whose names say nothing taken by their shape: {', '.join(moved)}"
