"""Camera files: a run's cameras.json and nerfstudio's transforms.json, read with one-line errors,
names checked before they become paths."""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

from mi_pipeline.camera import Camera, cameras_from_json, from_nerfstudio, is_rigid
from mi_pipeline.io.rundir import NAME_RE, check_name

# nerfstudio camera models that project as a pinhole (OPENCV's distortion coefficients aside).
PINHOLE_MODELS = ("PINHOLE", "SIMPLE_PINHOLE", "OPENCV", "SIMPLE_RADIAL", "RADIAL")
_DISTORTION = ("k1", "k2", "k3", "k4", "p1", "p2")
_INTRINSICS = ("camera_model", "fl_x", "fl_y", "cx", "cy", "w", "h", "camera_angle_x", *_DISTORTION)


def check_camera_names(cams: list[Camera]) -> list[Camera]:
    """Return ``cams`` when every name is a safe folder name and none repeats; ValueError otherwise."""
    seen: set[str] = set()
    for c in cams:
        check_name(c.name, "camera")
        if c.name in seen:
            raise ValueError(f"camera name {c.name!r} is used twice")
        seen.add(c.name)
    return cams


def _read_json(p: Path) -> object:
    if not p.is_file():
        raise ValueError(f"{p}: no such cameras file")
    try:
        return json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{p}: not valid JSON ({e})") from None


def read_cameras_file(path: str | Path) -> list[Camera]:
    """Cameras from a cameras.json file; ValueError with one line when malformed."""
    p = Path(path)
    return _cameras_json(_read_json(p), p)


def _cameras_json(doc: object, p: Path) -> list[Camera]:
    """The cameras of cameras.json document ``doc`` read from ``p`` (named in errors)."""
    try:
        return check_camera_names(cameras_from_json(doc))
    except ValueError as e:
        raise ValueError(f"{p}: {e}") from None


def read_given_cameras(path: str | Path) -> tuple[list[Camera], bool]:
    """The cameras of a file given to the views stage, and whether they are in the scene file's frame:
    a nerfstudio transforms.json (a ``frames`` list, :func:`transforms_cameras`) is, a run's
    cameras.json (:func:`read_cameras_file`) is in the run's frame."""
    p = Path(path)
    doc = _read_json(p)
    if isinstance(doc, dict) and "frames" in doc:
        return transforms_cameras(doc, p), True
    return _cameras_json(doc, p), False


def _image_size(folder: Path, frame: dict) -> tuple[int, int]:
    """(w, h) of a frame's image (``file_path`` relative to the transforms.json's folder; the NeRF
    scenes leave out its ``.png``); KeyError "w" when there is none to read."""
    from PIL import Image

    rel = Path(str(frame.get("file_path", "")))
    for candidate in (folder / rel, folder / rel.with_name(rel.name + ".png")):
        if rel.name and candidate.is_file():
            with Image.open(candidate) as im:
                return im.size
    raise KeyError("w")


def transforms_cameras(doc: object, p: Path) -> list[Camera]:
    """The frames of a nerfstudio transforms.json document ``doc`` read from ``p`` (ns-process-data's
    COLMAP output, Blender add-ons, this project's datasets) as cameras, in the frame its matrices
    are written in; ValueError with one line, naming ``p``, when malformed.

    Intrinsics are read once for all frames and per frame (a frame's own win): ``fl_x`` and ``w``
    (or the NeRF scenes' ``camera_angle_x``) give the horizontal field of view; without ``w`` and
    ``h`` the frame's image gives its size. The views are
    rendered as centred pinholes with square pixels, so fisheye and equirectangular models are
    refused, and lens distortion, an ``fl_y`` unlike ``fl_x`` or an off-centre principal point are
    left out with one warning line. Frames are named after their images (``images/frame_00012.png``
    is ``frame_00012``) when those names are distinct and safe as folder names, else 00, 01, ...
    """
    frames = doc.get("frames") if isinstance(doc, dict) else None
    if not isinstance(frames, list) or not frames or not all(isinstance(f, dict) for f in frames):
        raise ValueError(f"{p}: a transforms.json needs a non-empty 'frames' list of objects")
    stems = [Path(str(f.get("file_path", ""))).stem for f in frames]
    named = len(set(stems)) == len(stems) and all(NAME_RE.fullmatch(s) for s in stems)
    shared = {k: doc[k] for k in _INTRINSICS if k in doc}
    cams, left_out = [], set()
    for i, frame in enumerate(frames):
        name = stems[i] if named else f"{i:02d}"
        f = {**shared, **{k: frame[k] for k in _INTRINSICS if k in frame}}
        model = str(f.get("camera_model", "PINHOLE"))
        if model not in PINHOLE_MODELS:
            raise ValueError(f"{p}: frame {name}: camera model {model} is not a pinhole "
                             f"(use one of {', '.join(PINHOLE_MODELS)})")
        try:
            w, h = (int(f["w"]), int(f["h"])) if "w" in f and "h" in f else _image_size(p.parent, frame)
            fx = float(f["fl_x"]) if "fl_x" in f else 0.5 * w / math.tan(0.5 * float(f["camera_angle_x"]))
            fy, cx, cy = float(f.get("fl_y", fx)), float(f.get("cx", 0.5 * w)), float(f.get("cy", 0.5 * h))
            distorted = any(float(f.get(k, 0.0)) != 0.0 for k in _DISTORTION)
        except KeyError as e:
            raise ValueError(f"{p}: frame {name}: no {e.args[0]} (image size w, h or the frame's image, "
                             "and fl_x or camera_angle_x)") from None
        except (TypeError, ValueError) as e:
            raise ValueError(f"{p}: frame {name}: malformed intrinsics ({e})") from None
        if distorted:
            left_out.add("lens distortion")
        if not math.isclose(fx, fy, rel_tol=1e-3):
            left_out.add("fl_y unlike fl_x")
        if max(abs(cx - 0.5 * w), abs(cy - 0.5 * h)) > 0.5:
            left_out.add("an off-centre principal point")
        try:
            cam = from_nerfstudio({"transform_matrix": frame.get("transform_matrix"), "w": w, "h": h, "fl_x": fx,
                                   "fl_y": fx}, name)
        except ValueError as e:
            raise ValueError(f"{p}: {e}") from None
        if not is_rigid(cam.to_world):
            raise ValueError(f"{p}: frame {name}: transform_matrix is not a rigid transform")
        cams.append(cam)
    if left_out:
        logging.getLogger("mi_pipeline").warning(
            f"{p.name}: the views are rendered as centred pinholes with square pixels: "
            f"{', '.join(sorted(left_out))} left out")
    return check_camera_names(cams)
