"""Pinhole camera model, view schedules, projection math and conversions.

Conventions (DESIGN.md): world is Y up, meters. A camera's ``to_world`` is Mitsuba's
camera-to-world matrix whose columns are (left, up, forward, origin): camera space has
+x left, +y up, +z forward. Pixels are (u, v) = (column, row) with pixel centres at
half-integers; the image's row 0 is the top, column 0 is the left edge of the picture,
which is camera +x (so u grows towards camera -x). Every conversion to another convention
(OpenCV, MeshLab, glTF) lives in this module only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np


@dataclass(frozen=True)
class Camera:
    """A pinhole camera.

    Attributes:
        to_world: (4, 4) camera-to-world matrix, columns (left, up, forward, origin).
        fov_x_deg: full horizontal field of view in degrees.
        width: image width in pixels.
        height: image height in pixels.
        name: the view's name (the folder under RUN/views/).
    """

    to_world: np.ndarray = field(repr=False)
    fov_x_deg: float = 60.0
    width: int = 512
    height: int = 512
    name: str = "00"

    def __post_init__(self) -> None:
        m = np.asarray(self.to_world, dtype=np.float64)
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise ValueError("camera to_world must be a finite 4x4 matrix")
        if not (0.0 < self.fov_x_deg < 180.0):
            raise ValueError(f"camera fov_x_deg must be in (0, 180), got {self.fov_x_deg}")
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"camera size must be positive, got {self.width}x{self.height}")
        object.__setattr__(self, "to_world", m)

    @property
    def origin(self) -> np.ndarray:
        """(3,) camera centre in world space, meters."""
        return self.to_world[:3, 3].copy()

    @property
    def left(self) -> np.ndarray:
        """(3,) unit camera +x axis (image left) in world space."""
        return self.to_world[:3, 0].copy()

    @property
    def up(self) -> np.ndarray:
        """(3,) unit camera +y axis in world space."""
        return self.to_world[:3, 1].copy()

    @property
    def forward(self) -> np.ndarray:
        """(3,) unit viewing direction in world space."""
        return self.to_world[:3, 2].copy()

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (square pixels)."""
        return 0.5 * self.width / math.tan(math.radians(self.fov_x_deg) / 2.0)

    @property
    def fov_y_deg(self) -> float:
        """Full vertical field of view in degrees."""
        return math.degrees(2.0 * math.atan(0.5 * self.height / self.focal_px))

    def with_size(self, width: int, height: int) -> "Camera":
        """The same camera with another image size and the same horizontal field of view."""
        return replace(self, width=int(width), height=int(height))

    def world_to_camera(self) -> np.ndarray:
        """(4, 4) inverse of ``to_world``."""
        return np.linalg.inv(self.to_world)

    def intrinsics(self) -> np.ndarray:
        """(3, 3) OpenCV intrinsic matrix K (pixel centres at half-integers)."""
        f = self.focal_px
        return np.array([[f, 0.0, 0.5 * self.width], [0.0, f, 0.5 * self.height], [0.0, 0.0, 1.0]])

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project world points to pixels.

        Args:
            points: (..., 3) world positions, meters.
        Returns:
            pixels (..., 2) as (u, v) continuous pixel coordinates, and z (...,) the
            camera-space depth in meters (<= 0 behind the camera).
        """
        p = np.asarray(points, dtype=np.float64)
        m = self.world_to_camera()
        pc = p @ m[:3, :3].T + m[:3, 3]
        z = pc[..., 2]
        safe = np.where(np.abs(z) > 1e-12, z, 1e-12)
        f = self.focal_px
        u = 0.5 * self.width - f * pc[..., 0] / safe
        v = 0.5 * self.height - f * pc[..., 1] / safe
        return np.stack([u, v], axis=-1), z

    def unproject(self, pixels: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """World points at given pixels and camera-space z depths.

        Args:
            pixels: (..., 2) (u, v) pixel coordinates.
            depth: (...,) camera-space z in meters.
        Returns:
            (..., 3) world positions.
        """
        d = self.ray_directions_camera(pixels)
        pc = d * np.asarray(depth, dtype=np.float64)[..., None]
        return pc @ self.to_world[:3, :3].T + self.to_world[:3, 3]

    def ray_directions_camera(self, pixels: np.ndarray) -> np.ndarray:
        """(..., 3) camera-space directions with z = 1 through pixels (..., 2)."""
        px = np.asarray(pixels, dtype=np.float64)
        f = self.focal_px
        x = (0.5 * self.width - px[..., 0]) / f
        y = (0.5 * self.height - px[..., 1]) / f
        return np.stack([x, y, np.ones_like(x)], axis=-1)

    def pixel_centers(self) -> np.ndarray:
        """(H, W, 2) (u, v) coordinates of every pixel centre."""
        u, v = np.meshgrid(np.arange(self.width) + 0.5, np.arange(self.height) + 0.5)
        return np.stack([u, v], axis=-1)


def look_at(
    origin: np.ndarray,
    target: np.ndarray,
    up: np.ndarray = (0.0, 1.0, 0.0),
    fov_x_deg: float = 60.0,
    width: int = 512,
    height: int = 512,
    name: str = "00",
) -> Camera:
    """A camera at ``origin`` looking at ``target``, built like Mitsuba's ``look_at``."""
    o = np.asarray(origin, dtype=np.float64)
    fwd = np.asarray(target, dtype=np.float64) - o
    norm = np.linalg.norm(fwd)
    if norm < 1e-12:
        raise ValueError("look_at: origin and target coincide")
    fwd /= norm
    left = np.cross(np.asarray(up, dtype=np.float64), fwd)
    if np.linalg.norm(left) < 1e-9:
        raise ValueError("look_at: up is parallel to the viewing direction")
    left /= np.linalg.norm(left)
    new_up = np.cross(fwd, left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, new_up, fwd, o
    return Camera(m, fov_x_deg, int(width), int(height), name)


# --- Schedules ------------------------------------------------------------------------


def _orbit(cam: Camera, target: np.ndarray, d_lon_deg: float, d_lat_deg: float, name: str) -> Camera:
    """Rotate ``cam`` around ``target`` by longitude (about world Y) and latitude offsets."""
    offset = cam.origin - target
    radius = float(np.linalg.norm(offset))
    lon = math.atan2(offset[0], offset[2]) + math.radians(d_lon_deg)
    lat = math.asin(np.clip(offset[1] / radius, -1.0, 1.0)) + math.radians(d_lat_deg)
    lat = float(np.clip(lat, math.radians(-85.0), math.radians(85.0)))
    new = target + radius * np.array(
        [math.cos(lat) * math.sin(lon), math.sin(lat), math.cos(lat) * math.cos(lon)]
    )
    return look_at(new, target, (0.0, 1.0, 0.0), cam.fov_x_deg, cam.width, cam.height, name)


# Maps (N, 3) world points to (N,) bool: True where a camera may stand (free space).
FreeTest = Callable[[np.ndarray], np.ndarray]
# Maps N cameras to (N,) bool: True where a view sees into the room, not only what stands within reach.
ViewTest = Callable[[list["Camera"]], np.ndarray]


class NoFreePath(ValueError):
    """No camera path of the asked shape stays in free space."""


def paper_schedule(
    first: Camera,
    target: np.ndarray,
    d_lon_deg: float = 25.0,
    d_lat_deg: float = 25.0,
    free: FreeTest | None = None,
    open_view: ViewTest | None = None,
) -> list[Camera]:
    """The paper's five-view schedule: ``first``, then four views orbiting ``target``.

    Views 01-04 are offset from view 00 by (+lon, 0), (-lon, 0), (0, +lat), (0, -lat)
    degrees of longitude (about world Y through ``target``) and latitude. With ``free``,
    a view whose centre is not free moves closer to the target (shorter orbit radius),
    then to a smaller offset, until it is; with no free place it keeps view 00's centre.
    With ``open_view`` too, the first free place whose view it passes is taken before any
    it fails (a view from under a table sees its legs, not the room).
    """
    first = replace(first, name="00")
    target = np.asarray(target, dtype=np.float64)
    offsets = [(d_lon_deg, 0.0), (-d_lon_deg, 0.0), (0.0, d_lat_deg), (0.0, -d_lat_deg)]
    cams = [first]
    for i, (dlon, dlat) in enumerate(offsets, start=1):
        name = f"{i:02d}"
        if free is None:
            cams.append(_orbit(first, target, dlon, dlat, name))
            continue
        # Candidates in order of preference: full offset at shrinking radius, then smaller offsets.
        tries = [(a, r) for a in (1.0, 0.5, 0.25) for r in (1.0, 0.85, 0.7, 0.55, 0.4)]
        orbits = [_orbit(first, target, a * dlon, a * dlat, name) for a, _ in tries]
        origins = np.stack([target + r * (c.origin - target) for c, (_, r) in zip(orbits, tries)])
        ok = np.flatnonzero(free(origins))
        if open_view is not None and len(ok):
            seen = open_view([look_at(origins[k], target, (0.0, 1.0, 0.0), first.fov_x_deg, first.width, first.height, name)
                              for k in ok])
            ok = np.concatenate([ok[seen], ok[~seen]])
        k = int(ok[0]) if len(ok) else None
        origin = origins[k] if k is not None else first.origin
        cams.append(look_at(origin, target, (0.0, 1.0, 0.0), first.fov_x_deg, first.width, first.height, name))
    return cams


def fly_through(
    first: Camera,
    target: np.ndarray,
    n_frames: int = 100,
    sweep_lon_deg: float = 30.0,
    sweep_lat_deg: float = 10.0,
    dolly: float = 0.15,
    free: FreeTest | None = None,
) -> list[Camera]:
    """A smooth camera path of ``n_frames`` around ``first`` for consistency evaluation.

    The camera swings in longitude by +-``sweep_lon_deg``/2 (one sine period), bobs in
    latitude by +-``sweep_lat_deg``/2 and dollies towards the target by up to ``dolly``
    of the distance, always looking at ``target``. Consecutive frames move by a small,
    smoothly varying step, as a hand-held fly-through would. With ``free``, the whole
    path's amplitudes shrink together (down to 1/20) until every frame's centre is free,
    so the path stays smooth; :class:`NoFreePath` when even the smallest leaves free space (a
    camera that stood still would measure no flicker at all).
    """
    if n_frames < 2:
        raise ValueError("fly_through needs at least 2 frames")
    target = np.asarray(target, dtype=np.float64)
    for amp in (1.0, 0.75, 0.5, 0.35, 0.25, 0.15, 0.1, 0.05):
        path = _sweep(first, target, n_frames, amp * sweep_lon_deg, amp * sweep_lat_deg, amp * dolly)
        if free is None or bool(np.all(free(np.stack([c.origin for c in path])))):
            return path
    raise NoFreePath(f"no fly-through around camera {first.name!r} stays in free space "
                     f"(even at 1/20 of a {sweep_lon_deg:g} degree sweep)")


def _sweep(first: Camera, target: np.ndarray, n_frames: int, sweep_lon_deg: float, sweep_lat_deg: float, dolly: float) -> list[Camera]:
    """The frames of :func:`fly_through` for given amplitudes."""
    cams = []
    for i in range(n_frames):
        s = i / (n_frames - 1)
        lon = 0.5 * sweep_lon_deg * math.sin(2.0 * math.pi * s)
        lat = 0.5 * sweep_lat_deg * math.sin(4.0 * math.pi * s)
        cam = _orbit(first, target, lon, lat, f"{i:03d}")
        k = dolly * 0.5 * (1.0 - math.cos(2.0 * math.pi * s))
        origin = cam.origin + k * (target - cam.origin)
        cams.append(look_at(origin, target, (0.0, 1.0, 0.0), first.fov_x_deg, first.width, first.height, f"{i:03d}"))
    return cams


def frame_bounds(
    bbox_min: np.ndarray, bbox_max: np.ndarray, fov_x_deg: float = 60.0, width: int = 512, height: int = 512
) -> tuple[Camera, np.ndarray]:
    """A first view that frames an axis-aligned box from outside, and its target.

    Looks at the box centre from the +z, +x, +y octant along (1, 0.6, 1.6) at a distance
    where the box's bounding sphere fits the smaller field of view.
    """
    lo, hi = np.asarray(bbox_min, float), np.asarray(bbox_max, float)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)
    cam = look_at(centre + (0, 0, 1), centre, fov_x_deg=fov_x_deg, width=width, height=height)
    half_fov = math.radians(min(cam.fov_x_deg, cam.fov_y_deg)) / 2.0
    dist = radius / math.sin(half_fov) * 1.05
    direction = np.array([1.0, 0.6, 1.6])
    direction /= np.linalg.norm(direction)
    return look_at(centre + dist * direction, centre, fov_x_deg=fov_x_deg, width=width, height=height), centre


# --- JSON (cameras.json of DESIGN.md) ---------------------------------------------------


def cameras_to_json(cameras: list[Camera]) -> dict:
    """The cameras.json document for ``cameras``."""
    return {
        "cameras": [
            {
                "name": c.name,
                "to_world": [[float(x) for x in row] for row in c.to_world],
                "fov_x_deg": float(c.fov_x_deg),
                "width": int(c.width),
                "height": int(c.height),
            }
            for c in cameras
        ]
    }


def is_rigid(to_world: np.ndarray) -> bool:
    """Whether a (4, 4) matrix is a rotation and a translation (to 1e-4), as a camera's to_world must be."""
    r = np.asarray(to_world)[:3, :3]
    return bool(np.allclose(r.T @ r, np.eye(3), atol=1e-4) and np.allclose(np.asarray(to_world)[3], [0, 0, 0, 1]))


def cameras_from_json(doc: object) -> list[Camera]:
    """Parse a cameras.json document; raises ValueError naming what is malformed."""
    if not isinstance(doc, dict) or not isinstance(doc.get("cameras"), list) or not doc["cameras"]:
        raise ValueError("cameras.json must be an object with a non-empty 'cameras' list")
    cams = []
    for i, c in enumerate(doc["cameras"]):
        if not isinstance(c, dict) or "to_world" not in c:
            raise ValueError(f"cameras.json: camera {i} has no 'to_world'")
        try:
            m = np.asarray(c["to_world"], dtype=np.float64)
            cam = Camera(
                m,
                float(c.get("fov_x_deg", 60.0)),
                int(c.get("width", 512)),
                int(c.get("height", 512)),
                str(c.get("name", f"{i:02d}")),
            )
        except (TypeError, ValueError) as e:
            raise ValueError(f"cameras.json: camera {i}: {e}") from None
        if not is_rigid(cam.to_world):
            raise ValueError(f"cameras.json: camera {i}: to_world is not a rigid transform")
        cams.append(cam)
    return cams


# --- Conversions -------------------------------------------------------------------------

# Camera-space axis flip between Mitsuba (+x left, +y up, +z fwd) and OpenCV (+x right, +y down, +z fwd).
_MI_TO_CV = np.diag([-1.0, -1.0, 1.0])
# ... and between Mitsuba and OpenGL/glTF (+x right, +y up, -z fwd).
_MI_TO_GL = np.diag([-1.0, 1.0, -1.0])


def to_opencv(cam: Camera) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """OpenCV (K (3,3), R (3,3), t (3,)) with x_cam = R @ x_world + t."""
    r_c2w = cam.to_world[:3, :3] @ _MI_TO_CV
    r = r_c2w.T
    t = -r @ cam.origin
    return cam.intrinsics(), r, t


def from_opencv(k: np.ndarray, r: np.ndarray, t: np.ndarray, width: int, height: int, name: str = "00") -> Camera:
    """Inverse of :func:`to_opencv` (square pixels, centred principal point assumed)."""
    m = np.eye(4)
    m[:3, :3] = np.asarray(r).T @ _MI_TO_CV
    m[:3, 3] = -np.asarray(r).T @ np.asarray(t)
    fov = math.degrees(2.0 * math.atan(0.5 * width / float(k[0][0])))
    return Camera(m, fov, int(width), int(height), name)


def to_opengl(cam: Camera) -> np.ndarray:
    """(4, 4) camera-to-world matrix in the OpenGL camera axes (+x right, +y up, +z backward),
    as glTF camera nodes and nerfstudio's ``transform_matrix`` take it."""
    m = cam.to_world.copy()
    m[:3, :3] = cam.to_world[:3, :3] @ _MI_TO_GL
    return m


def to_nerfstudio(cam: Camera) -> dict:
    """The nerfstudio ``transforms.json`` fields of ``cam``: ``transform_matrix`` (:func:`to_opengl`,
    row major) and the pinhole intrinsics ``fl_x fl_y cx cy w h`` in pixels, with pixel centres
    at half-integers (so a centred principal point is ``cx = w / 2``)."""
    f = cam.focal_px
    return {"transform_matrix": [[float(x) for x in row] for row in to_opengl(cam)], "fl_x": f, "fl_y": f,
            "cx": 0.5 * cam.width, "cy": 0.5 * cam.height, "w": int(cam.width), "h": int(cam.height)}


def from_nerfstudio(frame: dict, name: str = "00") -> Camera:
    """Inverse of :func:`to_nerfstudio`; raises ValueError for intrinsics this camera model lacks
    (non-square pixels or an off-centre principal point)."""
    try:
        w, h, fx, fy = int(frame["w"]), int(frame["h"]), float(frame["fl_x"]), float(frame["fl_y"])
        cx, cy = float(frame.get("cx", 0.5 * w)), float(frame.get("cy", 0.5 * h))
        m = np.asarray(frame["transform_matrix"], dtype=np.float64)
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"camera {name}: malformed nerfstudio frame ({e.__class__.__name__}: {e})") from None
    if not (math.isclose(fx, fy, rel_tol=1e-6) and math.isclose(cx, 0.5 * w, abs_tol=1e-6)
            and math.isclose(cy, 0.5 * h, abs_tol=1e-6)):
        raise ValueError(f"camera {name}: only square pixels and a centred principal point are supported")
    if m.shape != (4, 4):
        raise ValueError(f"camera {name}: transform_matrix must be 4x4")
    m = m.copy()
    m[:3, :3] = m[:3, :3] @ _MI_TO_GL
    return Camera(m, math.degrees(2.0 * math.atan(0.5 * w / fx)), w, h, name)


def to_gltf(cam: Camera) -> tuple[np.ndarray, dict]:
    """glTF node matrix (4,4) and perspective camera dict (yfov radians, aspectRatio)."""
    node = to_opengl(cam)
    persp = {
        "yfov": math.radians(cam.fov_y_deg),
        "aspectRatio": cam.width / cam.height,
        "znear": 0.01,
        "zfar": 1000.0,
    }
    return node, persp


def from_gltf(node_matrix: np.ndarray, yfov_rad: float, width: int, height: int, name: str = "00") -> Camera:
    """Inverse of :func:`to_gltf`."""
    m = np.asarray(node_matrix, dtype=np.float64).copy()
    m[:3, :3] = m[:3, :3] @ _MI_TO_GL
    f = 0.5 * height / math.tan(yfov_rad / 2.0)
    fov_x = math.degrees(2.0 * math.atan(0.5 * width / f))
    return Camera(m, fov_x, int(width), int(height), name)


def to_meshlab(cam: Camera, pixel_size_mm: float = 0.0369161) -> dict[str, str]:
    """Attributes of a MeshLab ``<VCGCamera>`` element for ``cam`` (see NOTES.md)."""
    r = np.stack([-cam.left, cam.up, -cam.forward])
    rot = np.eye(4)
    rot[:3, :3] = r
    t = -cam.origin

    def fmt(v: np.ndarray) -> str:
        return " ".join(f"{x:.9g}" for x in np.ravel(v))

    return {
        "TranslationVector": fmt(np.append(t, 1.0)),
        "RotationMatrix": fmt(rot),
        "FocalMm": f"{cam.focal_px * pixel_size_mm:.9g}",
        "PixelSizeMm": f"{pixel_size_mm:.9g} {pixel_size_mm:.9g}",
        "CenterPx": f"{cam.width / 2:.9g} {cam.height / 2:.9g}",
        "ViewportPx": f"{cam.width} {cam.height}",
        "LensDistortion": "0 0",
        "CameraType": "0",
    }
