"""The run directory: paths, the run.json manifest, stage ownership of files and staleness.

Each stage writes its files into ``RUN/.tmp-<stage>/`` (mirroring RUN's layout). When the
stage succeeds, the files it wrote the previous time are removed and the new ones moved in,
and run.json records the stage as done with its key, config, wall time, the files it owns
and the keys of the upstream stages it consumed. A crash during that swap is recorded
first ("swapping", with the old and new file lists), so the next attempt removes both: a
stage's output is always its old files, its new files, or nothing, never a mix. A process
writing a stage holds a lock on RUN (``flock``), and a second one is refused meanwhile.

A stage is *stale* when an upstream stage it consumed has been re-run since (its key
changed) or is itself stale; ``require`` refuses stale inputs unless forced. Keys include a
hash of the package's code, so no stage keeps outputs that an older version computed.
"""

from __future__ import annotations

import contextlib
import fcntl
import functools
import hashlib
import json
import os
import platform
import re
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

MANIFEST = "run.json"
NAME_RE = re.compile(r"[A-Za-z0-9_-]+")
# Stage order of a run; a stage can only consume stages before it.
STAGE_ORDER = ("views", "generate", "predict", "bake", "refine", "export", "relight", "evaluate")


class RunError(RuntimeError):
    """A run directory lacks what a stage needs; the message names the stage to run first."""


def check_name(name: str, what: str) -> str:
    """Return ``name`` when it is safe as a file or folder name (``[A-Za-z0-9_-]+``), else raise ValueError."""
    if not isinstance(name, str) or not NAME_RE.fullmatch(name):
        raise ValueError(f"{what} name {name!r} is not allowed (use letters, digits, '_' and '-')")
    return name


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
        return self.root / "views" / check_name(name, "view")

    def view_names(self) -> list[str]:
        """Names of the run's views in cameras.json order (empty before the views stage)."""
        if not self.cameras_path.is_file():
            return []
        return [c["name"] for c in json.loads(self.cameras_path.read_text())["cameras"]]

    # --- manifest ----------------------------------------------------------------
    def manifest(self) -> dict[str, Any]:
        """run.json as a dict (empty skeleton when missing)."""
        if self.manifest_path.is_file():
            return json.loads(self.manifest_path.read_text())
        return {"stages": {}, "versions": {}}

    def _write_manifest(self, m: dict[str, Any]) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        _atomic_write_text(self.manifest_path, json.dumps(m, indent=2, sort_keys=True, default=str))

    def stage_info(self, stage: str) -> dict[str, Any]:
        """The manifest entry of ``stage`` ({} when it never finished)."""
        s = self.manifest().get("stages", {}).get(stage, {})
        return s if s.get("status") == "done" else {}

    def update_stage(self, stage: str, **fields: Any) -> None:
        """Merge ``fields`` into the manifest entry of a finished ``stage``."""
        m = self.manifest()
        m["stages"][stage].update(fields)
        self._write_manifest(m)

    def key(self, stage: str) -> str | None:
        """The key ``stage`` finished with, or None."""
        return self.stage_info(stage).get("key")

    def stale_reason(self, stage: str) -> str | None:
        """Why a finished ``stage`` no longer matches its inputs (None when it is current).

        The reason names the earliest stage to re-run.
        """
        stages = self.manifest().get("stages", {})

        def reason(name: str) -> str | None:
            for up, key in sorted(stages.get(name, {}).get("inputs", {}).items(), key=lambda kv: STAGE_ORDER.index(kv[0])):
                info = stages.get(up, {})
                if info.get("status") != "done":
                    return f"'{up}' has no output any more: run `mi-pipeline {up} {self.root}`"
                deeper = reason(up)
                if deeper is not None:
                    return deeper
                if info.get("key") != key:
                    return f"'{up}' was re-run after '{name}': run `mi-pipeline {name} {self.root}`"
            return None

        return reason(stage)

    def require(self, stage: str, *paths: str, force: bool = False) -> str:
        """Return the key of ``stage``; raise RunError unless it is done, current and every relative path exists.

        ``force`` accepts a stale stage (its files are used as they are).
        """
        missing = [p for p in paths if not (self.root / p).exists()]
        info = self.stage_info(stage)
        if not info or missing:
            what = f" (missing {missing[0]})" if missing else ""
            raise RunError(f"{self.root} has no '{stage}' stage output{what}: run `mi-pipeline {stage}` first")
        why = None if force else self.stale_reason(stage)
        if why is not None:
            raise RunError(f"{self.root}: the '{stage}' output is stale ({why} first, or pass --force)")
        return info["key"]

    def is_current(self, stage: str, key: str) -> bool:
        """True when ``stage`` is done with the same input/config hash ``key``."""
        return self.key(stage) == key

    def atlas_source(self, force: bool = False) -> tuple[Path, dict[str, str]]:
        """The atlas later stages use: RUN/refine/ when the refine stage has run, else RUN/atlas/.

        Returns the folder and {stage: key} to record as consumed; raises RunError like
        :meth:`require` when that stage is missing or stale.
        """
        if self.stage_info("refine"):
            return self.root / "refine", {"refine": self.require("refine", "refine/basecolor.png", force=force)}
        return self.root / "atlas", {"bake": self.require("bake", "atlas/basecolor.png", force=force)}

    def drop(self, stage: str) -> None:
        """Remove ``stage``'s files and its manifest entry (nothing happens when it never ran)."""
        m = self.manifest()
        entry = m.get("stages", {}).pop(stage, None)
        if entry is not None:
            self._remove(entry.get("files", []))
            self._write_manifest(m)

    def _remove(self, files: list[str]) -> None:
        """Delete run-relative ``files`` and the folders they leave empty."""
        for rel in files:
            p = self.root / rel
            p.unlink(missing_ok=True)
            parent = p.parent
            while parent != self.root and parent.is_dir() and not any(parent.iterdir()):
                parent.rmdir()
                parent = parent.parent

    @contextlib.contextmanager
    def _locked(self, stage: str) -> Iterator[None]:
        """Hold an exclusive lock on RUN while ``stage`` writes into it: a second process writing the same
        run would delete this one's temporary folder and interleave their run.json updates."""
        fd = os.open(self.root, os.O_RDONLY)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise RunError(f"{self.root} is being written by another mi-pipeline process; let it finish "
                               f"before running '{stage}' on it") from None
            yield
        finally:
            os.close(fd)  # closing the descriptor releases the lock

    @contextlib.contextmanager
    def stage(self, stage: str, key: str = "", config: dict | None = None,
              inputs: dict[str, str] | None = None) -> Iterator[Path]:
        """Write a stage atomically and record it.

        Yields a temporary folder mirroring RUN; on success the stage's previous files are
        replaced by the new ones, and run.json records the stage's wall time (from entering
        this block), ``key``, ``config``, its files and ``inputs`` ({upstream stage: key}).
        On any exception the temporary folder is deleted, RUN and run.json are untouched,
        and the exception propagates. One process at a time writes a run: another one's stage
        raises RunError while it does.
        """
        if stage not in STAGE_ORDER:
            raise ValueError(f"unknown stage {stage!r}")
        created = not self.root.exists()
        self.root.mkdir(parents=True, exist_ok=True)
        with self._locked(stage):
            m = self.manifest()
            prev = m.setdefault("stages", {}).get(stage, {})
            if prev.get("status") == "swapping":
                # A crash during the last swap: neither its old nor its new files are trusted.
                self._remove(prev.get("files", []))
                del m["stages"][stage]
                self._write_manifest(m)
                prev = {}
            tmp = self.root / f".tmp-{stage}"
            shutil.rmtree(tmp, ignore_errors=True)
            tmp.mkdir(parents=True)
            t0, cpu0 = time.perf_counter(), time.process_time()
            try:
                yield tmp
            except BaseException:
                shutil.rmtree(tmp, ignore_errors=True)
                # A run directory this stage created is removed again, so bad input leaves nothing.
                if created and not any(self.root.iterdir()):
                    self.root.rmdir()
                raise
            new = sorted(str(p.relative_to(tmp)) for p in tmp.rglob("*") if p.is_file())
            old = prev.get("files", [])
            m["stages"][stage] = {"status": "swapping", "files": sorted(set(old) | set(new))}
            self._write_manifest(m)
            self._remove(sorted(set(old) - set(new)))
            for rel in new:
                dst = self.root / rel
                dst.parent.mkdir(parents=True, exist_ok=True)
                os.replace(tmp / rel, dst)
            shutil.rmtree(tmp, ignore_errors=True)
            m["stages"][stage] = {
                "status": "done",
                "key": key,
                "seconds": round(time.perf_counter() - t0, 3),
                # CPU seconds of the process (user + system, all threads): on a shared machine
                # they stay comparable when the wall time does not.
                "cpu_seconds": round(time.process_time() - cpu0, 3),
                "config": config or {},
                "inputs": inputs or {},
                "files": new,
                "finished": time.strftime("%Y-%m-%dT%H:%M:%S"),
            }
            m["versions"] = versions()
            self._write_manifest(m)


PACKAGE = Path(__file__).resolve().parents[1]


@functools.cache
def code_version(root: Path = PACKAGE) -> str:
    """A short hash of the package's files under ``root`` (bytecode caches and shipped weights
    aside: the predict stage hashes the weights it reads)."""
    h = hashlib.sha256()
    for q in sorted(root.rglob("*")):
        rel = q.relative_to(root)
        if q.is_file() and "__pycache__" not in rel.parts and rel.parts[:2] != ("svbrdf", "weights"):
            h.update(str(rel).encode())
            h.update(q.read_bytes())
    return h.hexdigest()[:16]


def hash_inputs(config: dict, *files: str | Path | None) -> str:
    """A short hash of a JSON-able config, the bytes of the given files or folders (None is
    skipped) and :func:`code_version`, so a stage re-runs after the code that made it changed.

    Files are read in 1 MiB blocks, so large weights are hashed without loading them whole.
    """
    h = hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode())
    h.update(code_version().encode())

    def add(p: Path) -> None:
        with p.open("rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)

    for f in files:
        if f is None:
            continue
        p = Path(f)
        if p.is_file():
            add(p)
        elif p.is_dir():
            for q in sorted(p.rglob("*")):
                if q.is_file():
                    h.update(str(q.relative_to(p)).encode())
                    add(q)
    return h.hexdigest()[:16]


def versions() -> dict[str, str]:
    """Versions of Python and the main dependencies that are importable."""
    from importlib import metadata

    out = {"python": platform.python_version()}
    for pkg in ("mi_pipeline", "mitsuba", "drjit", "numpy", "torch", "trimesh", "xatlas"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            out[pkg] = metadata.version(pkg)
    return out
