"""Free space of a scene and automatic cameras, decided by ray casts only.

Nothing here looks at which side a face's normal points to: a room whose faces point out
(a scaled modelling-tool cube) and the same room with faces pointing in give the same
answers. "Inside a solid" is decided by crossing parity: a point lies inside a connected
surface when most rays from it cross that surface an odd number of times. The enclosing
shell of a room (a component spanning the whole scene) is the one surface whose inside is
free space; in an object scene, inside any surface is inside geometry.

A room is closed (walls, floor and ceiling all round: no outside light reaches in) or walled
(walls and a floor but open above, as Apple's RoomPlan and many architectural exports leave
it): cameras stand inside either, and only a closed room is lit from inside alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mi_pipeline.camera import Camera, FreeTest, ViewTest, frame_bounds, look_at
from mi_pipeline.scene.mesh import Scene

# A point is enclosed when at least this fraction of its rays hits geometry.
ENCLOSED_HITS = 0.9
# Rays with |direction y| at most this are near-horizontal: walls stop them all in a walled room.
LEVEL_DY = 0.25
# A room is at least this tall and this wide in both horizontal directions (meters).
ROOM_MIN_HEIGHT, ROOM_MIN_WIDTH = 1.8, 1.5
# A view is open when its median ray reaches at least this share of the first view's median.
OPEN_SHARE = 0.5


def sphere_directions(n: int) -> np.ndarray:
    """(n, 3) unit directions spread evenly over the sphere (Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * k / n)
    theta = np.pi * (1.0 + 5.0**0.5) * k
    return np.stack([np.cos(theta) * np.sin(phi), np.cos(phi), np.sin(theta) * np.sin(phi)], axis=1)


def surface_components(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) connected-surface label per face, vertices welded by position.

    Loaders split vertices at UV or normal seams; welding at 1e-6 of the bounding-box
    diagonal makes a closed box one component again.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    v = np.asarray(vertices, np.float64)
    tol = 1e-6 * max(float(np.linalg.norm(v.max(axis=0) - v.min(axis=0))), 1e-12)
    _, weld = np.unique(np.round(v / tol).astype(np.int64), axis=0, return_inverse=True)
    f = weld.reshape(-1)[np.asarray(faces)]
    n_f = len(f)
    # Faces sharing a welded vertex are connected: a face-vertex incidence graph.
    rows = np.repeat(np.arange(n_f), 3)
    graph = coo_matrix((np.ones(3 * n_f), (rows, n_f + f.reshape(-1))), shape=(n_f + weld.max() + 1,) * 2)
    _, labels = connected_components(graph, directed=False)
    _, out = np.unique(labels[:n_f], return_inverse=True)
    return out.astype(np.int64)


@dataclass
class Probe:
    """What rays from P points in D directions found.

    Attributes:
        t: (P, D) distance to the first hit, meters; inf on a miss.
        odd: (P, C) fraction of each point's rays crossing component c an odd number of times.
    """

    t: np.ndarray
    odd: np.ndarray

    @property
    def hit_fraction(self) -> np.ndarray:
        """(P,) fraction of rays that hit something."""
        return np.isfinite(self.t).mean(axis=1)

    @property
    def clearance(self) -> np.ndarray:
        """(P,) distance to the nearest hit in any probed direction, meters."""
        return self.t.min(axis=1)


class FreeSpace:
    """Ray-cast queries on a scene: inside a solid, clearance, enclosure, room or object.

    Args:
        scene: the scene (its faces index the Mitsuba mesh's primitives).
        mi_scene: a Mitsuba scene of ``scene`` as one mesh (built when None).
        margin: clearance a free camera keeps from any surface, meters.
        n_dirs: rays per probed point.

    Attributes:
        is_room: a closed room (module docstring); ``is_walled``: a room closed or open above.
    """

    def __init__(self, scene: Scene, mi_scene: Any | None = None, margin: float = 0.3, n_dirs: int = 64):
        from mi_pipeline.render import mitsuba_scene

        self.scene = scene
        self.mi_scene = mi_scene if mi_scene is not None else mitsuba_scene.scene(scene)
        self.margin = float(margin)
        self.dirs = sphere_directions(n_dirs)
        self.labels = surface_components(scene.vertices, scene.faces)
        self.n_comp = int(self.labels.max()) + 1
        lo, hi = scene.bbox
        self.lo, self.hi = lo.astype(np.float64), hi.astype(np.float64)
        self.diag = float(np.linalg.norm(self.hi - self.lo))
        # Components spanning (almost) the whole scene on every axis are enclosing shells.
        c_lo = np.full((self.n_comp, 3), np.inf)
        c_hi = np.full((self.n_comp, 3), -np.inf)
        fv = scene.vertices[scene.faces].astype(np.float64)
        np.minimum.at(c_lo, self.labels, fv.min(axis=1))
        np.maximum.at(c_hi, self.labels, fv.max(axis=1))
        span = (c_hi - c_lo) / np.maximum(self.hi - self.lo, 1e-12)
        self.shell = np.all(span >= 0.9, axis=1)
        # Near-horizontal directions (within about 15 degrees): what walls must stop in a room open above. Rays
        # pointing down are no evidence: a cut-away room's floor, reaching past its missing wall, stops them too.
        self.level = np.abs(self.dirs[:, 1]) <= LEVEL_DY
        self.is_room, self.is_walled = self._classify()

    def probe(self, points: np.ndarray, max_crossings: int = 48) -> Probe:
        """Cast rays from (P, 3) points in the ``n_dirs`` sphere directions, following each through every surface."""
        pts = np.asarray(points, np.float64).reshape(-1, 3)
        d = self.dirs
        n_p, n_d = len(pts), len(d)
        o = np.repeat(pts, n_d, axis=0)
        dd = np.tile(d, (n_p, 1))
        ray_id = np.arange(n_p * n_d)
        first_t = np.full(n_p * n_d, np.inf)
        hits = [np.zeros(0, np.int64)]
        eps = 1e-5 * self.diag
        for k in range(max_crossings):
            if len(ray_id) == 0:
                break
            valid, t, prim, _ = _cast(self.mi_scene, o, dd)
            if k == 0:
                first_t[ray_id[valid]] = t[valid]
            hits.append(ray_id[valid] * self.n_comp + self.labels[prim[valid]])
            # Continue each hit ray just past its hit point (coincident duplicates are skipped).
            o = o[valid] + dd[valid] * (t[valid] + eps)[:, None]
            dd, ray_id = dd[valid], ray_id[valid]
        keys, counts = np.unique(np.concatenate(hits), return_counts=True)
        odd_keys = keys[counts % 2 == 1]
        # Odd crossings per (point, component), averaged over the point's directions.
        odd = np.zeros((n_p, self.n_comp))
        np.add.at(odd, ((odd_keys // self.n_comp) // n_d, odd_keys % self.n_comp), 1.0 / n_d)
        return Probe(first_t.reshape(n_p, n_d), odd)

    def solid(self, probe: Probe) -> np.ndarray:
        """(P,) True where a probed point lies inside a solid (a room's enclosing shell excepted)."""
        inside = probe.odd > 0.5
        if self.is_walled:
            inside = inside & ~self.shell[None, :]
        return inside.any(axis=1)

    def free(self, points: np.ndarray, margin: float | None = None, enclosed: float = ENCLOSED_HITS) -> np.ndarray:
        """(P,) True where a camera may stand: outside solids, ``margin`` from surfaces, inside a room's
        enclosure (at least ``enclosed`` of the rays that tell it, :meth:`enclosure`, hit)."""
        pts = np.asarray(points, np.float64).reshape(-1, 3)
        p = self.probe(pts)
        margin = self.margin if margin is None else margin
        ok = ~self.solid(p) & (p.clearance >= margin)
        share = self.enclosure(p)
        if share is not None:
            ok &= share >= enclosed
        if self.is_walled and not self.is_room:
            # Below the walls' top too: just above an open room, the rays going down still all hit it.
            ok &= pts[:, 1] <= self.hi[1] - margin
        return ok

    def enclosure(self, probe: Probe) -> np.ndarray | None:
        """(P,) how enclosed the probe's points are: the fraction of all their rays that hit in a closed
        room, of their near-horizontal ones in a walled one; None in an object scene or a cut-away."""
        if self.is_room:
            return probe.hit_fraction
        return self.level_hit_fraction(probe) if self.is_walled else None

    @property
    def enclosure_test(self) -> FreeTest | None:
        """What turntables and scattered cameras keep to: :meth:`free` inside a room (closed or walled), None
        (anywhere) in an object scene or a cut-away room, whose views look in from outside."""
        return self.free if self.is_walled else None

    def level_hit_fraction(self, probe: Probe) -> np.ndarray:
        """(P,) fraction of the probe's near-horizontal rays that hit something (walls enclose the point)."""
        return np.isfinite(probe.t[:, self.level]).mean(axis=1)

    def free_around(self, origin: np.ndarray) -> FreeTest:
        """:meth:`free` for camera paths around a (3,) ``origin`` (a given view's centre): the
        clearance asked is lowered to half the origin's own where that is below the margin, and
        the enclosure asked to the origin's own where that is below :data:`ENCLOSED_HITS`, so
        that a path can start from a view standing close to a wall or in front of a doorway."""
        p = self.probe(np.asarray(origin, np.float64)[None])
        margin = min(self.margin, 0.5 * float(p.clearance[0]))
        share = self.enclosure(p)
        enclosed = ENCLOSED_HITS if share is None else min(ENCLOSED_HITS, float(share[0]))
        return lambda points: self.free(points, margin, enclosed)

    def open_test(self, first: Camera, share: float = OPEN_SHARE) -> ViewTest:
        """Which cameras see about as deep into the scene as ``first``: the median distance of their 24 x 24
        rays (:func:`_view_scores`) at least ``share`` of ``first``'s. A view from under a table or behind a
        chair's back sees mostly what stands within reach."""

        def depth(cams: list[Camera]) -> np.ndarray:
            origins = np.stack([c.origin for c in cams])
            return _view_scores(self, origins, np.stack([c.forward for c in cams]), first.fov_x_deg)[1]

        reach = share * float(depth([first])[0])
        return lambda cams: depth(cams) >= reach

    def inside_solid(self, point: np.ndarray) -> bool:
        """True when the (3,) point lies inside a solid object (not free space)."""
        return bool(self.solid(self.probe(np.asarray(point, np.float64)[None]))[0])

    def _classify(self) -> tuple[bool, bool]:
        """(closed room, walled room): room-sized, and most interior grid points outside solids have almost all
        their rays (closed) or almost all their near-horizontal rays (walled; a closed room is walled too) hit geometry."""
        size = self.hi - self.lo
        if size[1] < ROOM_MIN_HEIGHT or min(size[0], size[2]) < ROOM_MIN_WIDTH:
            return False, False
        p = self.probe(_grid(self.lo, self.hi, (5, 4, 5), inset=0.15))
        out = ~((p.odd > 0.5) & ~self.shell[None, :]).any(axis=1)
        if not out.any():
            return False, False
        # Most of the space outside solids is enclosed (not just a cavity under a table).
        closed = bool((p.hit_fraction >= ENCLOSED_HITS)[out].mean() >= 0.5)
        walled = closed or bool((self.level_hit_fraction(p) >= ENCLOSED_HITS)[out].mean() >= 0.5)
        return closed, walled


def _grid(lo: np.ndarray, hi: np.ndarray, counts: tuple[int, int, int], inset: float) -> np.ndarray:
    """(N, 3) points on a regular grid inside the box, ``inset`` of each extent away from its faces."""
    axes = [np.linspace(lo[i] + inset * (hi[i] - lo[i]), hi[i] - inset * (hi[i] - lo[i]), counts[i]) for i in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _cast(mi_scene: Any, origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First hits of rays (N, 3) or (3,) origins, (N, 3) unit directions: (valid (N,), t (N,), prim (N,), |normal . y| (N,))."""
    from mi_pipeline.render.gbuffers import intersect

    import drjit as dr

    si = intersect(mi_scene, origins, np.asarray(dirs, np.float64))
    valid, t, prim, ny = si.is_valid(), si.t, si.prim_index, si.n.y
    # One kernel for the four outputs: read one by one, each would be a kernel of its own.
    dr.eval(valid, t, prim, ny)
    return (np.asarray(valid).astype(bool), np.asarray(t, np.float64), np.asarray(prim).astype(np.int64),
            np.abs(np.asarray(ny)))


def _floor_height(space: FreeSpace, points: np.ndarray, sign: float) -> np.ndarray:
    """(N,) height of the horizontal surface straight below (sign -1) or above (+1) each point; NaN where none."""
    valid, t, _, ny = _cast(space.mi_scene, points, np.tile([0.0, sign, 0.0], (len(points), 1)))
    # Horizontal surfaces only, whichever side faces up (winding ignored).
    flat = valid & (ny > 0.9)
    return np.where(flat, points[:, 1] + sign * np.where(flat, t, 0.0), np.nan)


def room_levels(space: FreeSpace) -> tuple[float | None, float]:
    """(floor height or None when no floor is found, ceiling height or the top of the bounds), meters.

    Vertical rays from a 9 x 9 grid at mid height: the floor is the low 10th percentile of
    the horizontal surfaces below, the ceiling the high 90th percentile of those above.
    """
    lo, hi = space.lo, space.hi
    mid = 0.5 * (lo[1] + hi[1])
    probe = _grid(np.array([lo[0], mid, lo[2]]), np.array([hi[0], mid, hi[2]]), (9, 1, 9), inset=0.05)
    below, above = _floor_height(space, probe, -1.0), _floor_height(space, probe, 1.0)
    floor = float(np.nanpercentile(below, 10)) if np.isfinite(below).mean() >= 0.3 else None
    top = float(np.nanpercentile(above, 90)) if np.isfinite(above).mean() >= 0.3 else float(hi[1])
    return floor, top


def lamp_positions(space: FreeSpace, n: int = 2, height: float = 0.7) -> np.ndarray:
    """(k <= n, 3) free points at ``height`` of the way from floor to ceiling, spread apart (farthest-point order)."""
    floor, top = room_levels(space)
    base = floor if floor is not None else space.lo[1]
    y = base + height * (top - base)
    cand = _grid(np.array([space.lo[0], y, space.lo[2]]), np.array([space.hi[0], y, space.hi[2]]), (7, 1, 7), inset=0.1)
    cand = cand[space.free(cand)]
    if len(cand) == 0:
        return cand
    # Start at the candidate nearest the room's centre, then add the farthest from those chosen.
    centre = 0.5 * (space.lo + space.hi)
    chosen = [int(np.argmin(np.linalg.norm(cand - centre, axis=1)))]
    while len(chosen) < min(n, len(cand)):
        d = np.min(np.linalg.norm(cand[:, None] - cand[chosen][None], axis=2), axis=1)
        chosen.append(int(np.argmax(d)))
    return cand[chosen]


def _view_rays(origins: np.ndarray, forwards: np.ndarray, fov_x_deg: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Rays of low-resolution (n x n) views from (K, 3) origins along (K, 3) forwards: (K n², 3) origins and unit directions, view by view."""
    pix = look_at(np.zeros(3), np.array([0.0, 0.0, 1.0]), fov_x_deg=fov_x_deg, width=n, height=n)
    d = pix.ray_directions_camera(pix.pixel_centers()).reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    frames = np.stack([look_at(o, o + f, fov_x_deg=fov_x_deg).to_world[:3, :3] for o, f in zip(origins, forwards)])
    return np.repeat(origins, n * n, axis=0), np.einsum("kij,pj->kpi", frames, d).reshape(-1, 3)


def _view_scores(space: FreeSpace, origins: np.ndarray, forwards: np.ndarray, fov_x_deg: float, n: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """Score and median hit distance of low-resolution (n x n) views from (K, 3) origins along (K, 3) forwards.

    The score counts the distinct parts covering at least 1% of the pixels, plus the hit fraction.
    """
    k = len(origins)
    valid, t, prim, _ = _cast(space.mi_scene, *_view_rays(origins, forwards, fov_x_deg, n))
    view = np.repeat(np.arange(k), n * n)
    n_parts = len(space.scene.part_names)
    part = space.scene.face_part[np.where(valid, prim, 0)]
    counts = np.bincount(view[valid] * n_parts + part[valid], minlength=k * n_parts).reshape(k, n_parts)
    hit = valid.reshape(k, n * n)
    dist = np.where(hit, t.reshape(k, n * n), np.nan)
    with np.errstate(all="ignore"):
        median = np.nan_to_num(np.nanmedian(dist, axis=1))
    return (counts >= 0.01 * n * n).sum(axis=1) + hit.mean(axis=1), median


def _standing_points(space: FreeSpace, eye_height: float) -> np.ndarray:
    """(K, 3) places on a 9 x 9 grid at eye height where a person could stand; (0, 3) when there is none.

    The floor (and ceiling) heights are found by vertical rays. A place stands on the floor
    (nothing but floor straight below) and is free (:meth:`FreeSpace.free`) at eye and knee
    height; the clearance asked halves (twice at most) until some place passes.
    """
    lo, hi = space.lo, space.hi
    mid = 0.5 * (lo[1] + hi[1])
    floor, top = room_levels(space)
    y = floor + min(eye_height, 0.6 * (top - floor)) if floor is not None else mid
    cand = _grid(np.array([lo[0], y, lo[2]]), np.array([hi[0], y, hi[2]]), (9, 1, 9), inset=0.08)
    stand = np.ones(len(cand), bool)
    if floor is not None:
        # Standing on the floor: the first surface below is at floor height, not on furniture.
        stand = np.abs(_floor_height(space, cand, -1.0) - floor) < 0.05 * (top - floor)
    # Clear of furniture at eye height and at knee height (as a person standing there would be).
    waist = cand - np.array([0.0, 0.7 * (y - (floor if floor is not None else lo[1])), 0.0])
    margin = space.margin
    for _ in range(3):
        ok = stand & space.free(cand, margin) & space.free(waist, margin)
        if ok.any():
            break
        margin *= 0.5
    return cand[ok]


def _headings(n_yaw: int, pitch_deg: float = -10.0) -> np.ndarray:
    """(n_yaw, 3) unit view directions at equal steps of heading about +Y, pitched ``pitch_deg``."""
    pitch = math.radians(pitch_deg)
    yaw = 2.0 * math.pi * np.arange(n_yaw) / n_yaw
    return np.stack([math.cos(pitch) * np.sin(yaw), np.full(n_yaw, math.sin(pitch)), math.cos(pitch) * np.cos(yaw)], axis=1)


def room_first_view(
    space: FreeSpace, fov_x_deg: float = 65.0, width: int = 512, height: int = 512, eye_height: float = 1.6, n_yaw: int = 16
) -> tuple[Camera, np.ndarray] | None:
    """A first view standing in the room's free space at eye height, facing the most content.

    Each standing place (:func:`_standing_points`) is scored over ``n_yaw`` headings pitched
    10 degrees down (:func:`_view_scores`). Returns (camera, target on the view's axis at the
    median hit distance), or None when no place is free.
    """
    cand = _standing_points(space, eye_height)
    if len(cand) == 0:
        return None
    fwd = _headings(n_yaw)
    origins, forwards = np.repeat(cand, n_yaw, axis=0), np.tile(fwd, (len(cand), 1))
    score, dist = _view_scores(space, origins, forwards, fov_x_deg)
    best = int(np.argmax(score))
    target = origins[best] + forwards[best] * max(float(dist[best]), 1e-3)
    return look_at(origins[best], target, fov_x_deg=fov_x_deg, width=width, height=height, name="00"), target


def _seen_cells(space: FreeSpace, origins: np.ndarray, forwards: np.ndarray, fov_x_deg: float, cell: float,
                n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The surface cells that low-resolution (n x n) views from (K, 3) origins along (K, 3) forwards see.

    A cell is one part's surface within a ``cell``-metre cube of world space. Returns (view index,
    cell id) pairs, each pair once ((M,) int64 arrays, cell ids 0 .. C - 1), and each cell's part index (C,).
    """
    o, d = _view_rays(origins, forwards, fov_x_deg, n)
    valid, t, prim, _ = _cast(space.mi_scene, o, d)
    ijk = np.maximum(np.floor((o[valid] + d[valid] * t[valid, None] - space.lo) / cell).astype(np.int64), 0)
    part = space.scene.face_part[prim[valid]].astype(np.int64)
    # One int64 key per (part, cube): a 1-D unique is many times faster than one over rows.
    dims = ijk.max(axis=0, initial=0) + 1
    cube = (ijk[:, 0] * dims[1] + ijk[:, 1]) * dims[2] + ijk[:, 2]
    keys, cells = np.unique(part * int(np.prod(dims)) + cube, return_inverse=True)
    view = np.repeat(np.arange(len(origins)), n * n)[valid]
    m = len(keys)
    pairs = np.unique(view * m + cells.reshape(-1))
    return pairs // m, pairs % m, keys // int(np.prod(dims))


def room_schedule(space: FreeSpace, first: Camera, n: int = 5, eye_height: float = 1.6, n_yaw: int = 16,
                  cell: float = 0.1, rays: int = 32) -> list[Camera]:
    """``first`` (view 00), then ``n - 1`` views standing about the room, each seeing what the views before it did not.

    Candidates are the standing places of :func:`_standing_points` facing ``n_yaw`` headings pitched 10
    degrees down, with ``first``'s field of view and size. What a view sees is a set of surface cells
    (:func:`_seen_cells`, ``cell`` metres, ``rays`` x ``rays`` rays). Each next view is the candidate
    of largest gain: the share of each part's cells that it sees, summed over the parts (a chair counts
    as much as a wall), plus the share of all cells; a cell counts in full where no chosen view saw it
    and a tenth for each one that did (so that a room seen whole is seen again from new places).
    Only ``first`` when the room has no standing place.
    """
    first = replace(first, name="00")
    cand = _standing_points(space, eye_height)
    if n <= 1 or len(cand) == 0:
        return [first]
    fwd = _headings(n_yaw)
    origins = np.concatenate([first.origin[None], np.repeat(cand, n_yaw, axis=0)])
    forwards = np.concatenate([first.forward[None], np.tile(fwd, (len(cand), 1))])
    view, cells, part = _seen_cells(space, origins, forwards, first.fov_x_deg, cell, rays)
    # A cell's worth: 1 / (cells of its part) + 1 / (all cells), the cells any candidate sees.
    worth = 1.0 / np.bincount(part)[part] + 1.0 / len(part)
    times = np.zeros(len(part))
    times[cells[view == 0]] += 1
    cams = [first]
    for i in range(1, n):
        gain = np.bincount(view, weights=worth[cells] * 0.1 ** times[cells], minlength=len(origins))
        gain[0] = -1.0
        best = int(np.argmax(gain))
        times[cells[view == best]] += 1
        cams.append(look_at(origins[best], origins[best] + forwards[best], fov_x_deg=first.fov_x_deg,
                            width=first.width, height=first.height, name=f"{i:02d}"))
    return cams


def axis_target(mi_scene: Any, cam: Camera, fallback: np.ndarray) -> np.ndarray:
    """(3,) the first surface on ``cam``'s viewing axis, or the point of the axis nearest ``fallback`` (3,) when it hits nothing."""
    valid, t, _, _ = _cast(mi_scene, cam.origin[None], cam.forward[None])
    if valid[0]:
        return cam.origin + cam.forward * float(t[0])
    return cam.origin + cam.forward * max(float(np.dot(np.asarray(fallback) - cam.origin, cam.forward)), 1e-3)


def file_first_view(scene: Scene, cameras: list[Camera], mi_scene: Any | None = None) -> tuple[Camera, np.ndarray, int | None]:
    """The first view and target of a scene with file ``cameras``, and the index of the camera taken (None: automatic).

    The file's first camera, but in a closed room (see :class:`FreeSpace`) the first one standing inside it, else the
    automatic view (:func:`auto_first_view`): a camera outside sees only the backs of the walls (Blender's default
    camera, left in an exported room).
    """
    space = FreeSpace(scene, mi_scene)
    inside = [k for k, c in enumerate(cameras) if not space.is_room or space.free(c.origin[None], 0.0)[0]]
    if inside:
        cam = cameras[inside[0]]
        return cam, axis_target(space.mi_scene, cam, 0.5 * (space.lo + space.hi)), inside[0]
    cam, target, _ = auto_first_view(scene, space.mi_scene)
    return cam, target, None


def auto_first_view(scene: Scene, mi_scene: Any | None = None) -> tuple[Camera, np.ndarray, str]:
    """The automatic first view and target of a scene without cameras, and its kind ('room' or 'object').

    A room, closed or walled (see :class:`FreeSpace`), gets a view from inside its free space; an
    object (or a room without free space) is framed from outside by :func:`~mi_pipeline.camera.frame_bounds`.
    """
    space = FreeSpace(scene, mi_scene)
    if space.is_walled:
        found = room_first_view(space)
        if found is not None:
            return found[0], found[1], "room"
    cam, target = frame_bounds(space.lo, space.hi)
    return cam, target, "object"
