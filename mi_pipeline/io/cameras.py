"""cameras.json files: read with one-line errors, names checked before they become paths."""

from __future__ import annotations

import json
from pathlib import Path

from mi_pipeline.camera import Camera, cameras_from_json
from mi_pipeline.io.rundir import check_name


def check_camera_names(cams: list[Camera]) -> list[Camera]:
    """Return ``cams`` when every name is a safe folder name and none repeats; ValueError otherwise."""
    seen: set[str] = set()
    for c in cams:
        check_name(c.name, "camera")
        if c.name in seen:
            raise ValueError(f"camera name {c.name!r} is used twice")
        seen.add(c.name)
    return cams


def read_cameras_file(path: str | Path) -> list[Camera]:
    """Cameras from a cameras.json file; ValueError with one line when malformed."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"{p}: no such cameras file")
    try:
        doc = json.loads(p.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{p}: not valid JSON ({e})") from None
    try:
        return check_camera_names(cameras_from_json(doc))
    except ValueError as e:
        raise ValueError(f"{p}: {e}") from None
