"""The run directory: paths, the run.json manifest, and atomic stage writes.

Each stage writes its files into ``RUN/.tmp-<stage>/`` (mirroring RUN's layout); only when
the stage succeeds are they moved into place and the stage marked done in run.json, so a
crash never leaves a half-written stage. A stage whose inputs and config hash to the value
recorded in run.json is skipped.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import platform
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

MANIFEST = "run.json"


class RunError(RuntimeError):
    """A run directory lacks what a stage needs; the message names the stage to run first."""


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class RunDir:
    """A run directory ``RUN/`` as laid out in DESIGN.md."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    # --- paths -----------------------------------------------------------------
    @property
    def manifest_path(self) -> Path:
        return self.root / MANIFEST

    @property
    def cameras_path(self) -> Path:
        return self.root / "cameras.json"

    @property
    def scene_dir(self) -> Path:
        return self.root / "scene"

    def view_dir(self, name: str) -> Path:
        """``RUN/views/<name>/``."""
        return self.root / "views" / name

    def view_names(self) -> list[str]:
        """Names of the views that exist, in order."""
        d = self.root / "views"
        return sorted(p.name for p in d.iterdir() if p.is_dir()) if d.is_dir() else []

    # --- manifest ----------------------------------------------------------------
    def manifest(self) -> dict[str, Any]:
        """run.json as a dict (empty skeleton when missing)."""
        if self.manifest_path.is_file():
            return json.loads(self.manifest_path.read_text())
        return {"stages": {}, "versions": {}}

    def update_manifest(self, **fields: Any) -> None:
        """Merge top-level ``fields`` into run.json."""
        m = self.manifest()
        m.update(fields)
        self.root.mkdir(parents=True, exist_ok=True)
        _atomic_write_text(self.manifest_path, json.dumps(m, indent=2, sort_keys=True))

    def stage_done(self, stage: str) -> bool:
        return self.manifest().get("stages", {}).get(stage, {}).get("status") == "done"

    def require(self, stage: str, *paths: str) -> None:
        """Raise RunError unless ``stage`` is done and every relative path exists."""
        missing = [p for p in paths if not (self.root / p).exists()]
        if not self.stage_done(stage) or missing:
            what = f" (missing {missing[0]})" if missing else ""
            raise RunError(f"{self.root} has no '{stage}' stage output{what}: run `mi-pipeline {stage}` first")

    def is_current(self, stage: str, key: str) -> bool:
        """True when ``stage`` is done with the same input/config hash ``key``."""
        s = self.manifest().get("stages", {}).get(stage, {})
        return s.get("status") == "done" and s.get("key") == key

    @contextlib.contextmanager
    def stage(self, stage: str, key: str = "", config: dict | None = None) -> Iterator[Path]:
        """Write a stage atomically.

        Yields a temporary folder mirroring RUN; on success its files are moved into RUN
        (replacing older ones), and the stage is recorded in run.json with its wall time,
        ``key`` and ``config``. On any exception the temporary folder is deleted, RUN and
        run.json are untouched, and the exception propagates.
        """
        created = not self.root.exists()
        self.root.mkdir(parents=True, exist_ok=True)
        tmp = self.root / f".tmp-{stage}"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        t0 = time.perf_counter()
        try:
            yield tmp
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            # A run directory this stage created is removed again, so bad input leaves nothing.
            if created and not any(self.root.iterdir()):
                self.root.rmdir()
            raise
        for src in sorted(p for p in tmp.rglob("*") if p.is_file()):
            dst = self.root / src.relative_to(tmp)
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
        shutil.rmtree(tmp, ignore_errors=True)
        m = self.manifest()
        m.setdefault("stages", {})[stage] = {
            "status": "done",
            "key": key,
            "seconds": round(time.perf_counter() - t0, 3),
            "config": config or {},
            "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
        }
        m["versions"] = versions()
        _atomic_write_text(self.manifest_path, json.dumps(m, indent=2, sort_keys=True))


def hash_inputs(config: dict, *files: str | Path | None) -> str:
    """A short hash of a JSON-able config and the bytes of the given files or folders (None is skipped)."""
    h = hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode())
    for f in files:
        if f is None:
            continue
        p = Path(f)
        if p.is_file():
            h.update(p.read_bytes())
        elif p.is_dir():
            for q in sorted(p.rglob("*")):
                if q.is_file():
                    h.update(str(q.relative_to(p)).encode())
                    h.update(q.read_bytes())
    return h.hexdigest()[:16]


def versions() -> dict[str, str]:
    """Versions of Python and the main dependencies that are importable."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for pkg in ("mi_pipeline", "mitsuba", "drjit", "numpy", "torch", "trimesh", "xatlas"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            out[pkg] = metadata.version(pkg)
    return out
