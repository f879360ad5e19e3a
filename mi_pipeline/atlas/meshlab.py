"""The MeshLab reference baker: pymeshlab's ``compute_color_and_texture_from_active_rasters_projection``.

The same input as :func:`mi_pipeline.atlas.bake.bake` (views: camera, depth, maps) goes
into a MeshLab project: the scene as an OBJ with its atlas UVs, every face wound to point
towards the cameras (MeshLab draws its depth maps with back-face culling), one raster per
view with a ``VCGCamera`` (:func:`mi_pipeline.camera.to_meshlab`) and the view's map as
an 8-bit PNG. MeshLab bakes colour, so each map is its own bake: basecolor as sRGB,
roughness and metallic as grey RGB. The filter needs OpenGL through Qt, so it runs in a
child process on an X display (Xvfb started here when ``DISPLAY`` is unset).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from mi_pipeline.atlas.bake import MAP_CHANNELS, View
from mi_pipeline.camera import to_meshlab
from mi_pipeline.io.images import linear_to_srgb, read_png, srgb_to_linear, write_png
from mi_pipeline.scene.mesh import Scene

_MISSING = "the meshlab bake backend needs pymeshlab: pip install 'mi_pipeline[meshlab]'"


def _find_packages() -> tuple[Path, Path]:
    """(pymeshlab's folder, the Qt5 plugins folder of the PyQt5-Qt5 wheel)."""
    import importlib.util

    spec = importlib.util.find_spec("pymeshlab")
    if spec is None or spec.origin is None:
        raise ImportError(_MISSING)
    pml = Path(spec.origin).parent
    for base in map(Path, sys.path):
        plugins = base / "PyQt5" / "Qt5" / "plugins"
        if (plugins / "platforms").is_dir():
            return pml, plugins
    raise ImportError(_MISSING)


def _start_xvfb() -> tuple[subprocess.Popen, str]:
    """An Xvfb server on a free display; returns (process, ':N')."""
    r, w = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", "1280x1024x24", "-nolisten", "tcp"],
                            pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    with os.fdopen(r) as f:
        num = f.readline().strip()
    if not num:
        proc.kill()
        raise RuntimeError("could not start Xvfb for the meshlab backend (apt-get install xvfb libgl1-mesa-dri)")
    return proc, f":{num}"


def meshlab_env(display: str) -> dict[str, str]:
    """The environment a MeshLab child process needs on X display ``display``."""
    pml, plugins = _find_packages()
    env = dict(os.environ)
    env["DISPLAY"] = display
    env["QT_QPA_PLATFORM"] = "xcb"
    env["QT_PLUGIN_PATH"] = str(plugins)
    # The child imports this package from wherever the parent did.
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH", "")) if p)
    env["LD_LIBRARY_PATH"] = os.pathsep.join(p for p in (str(pml / "lib"), env.get("LD_LIBRARY_PATH", "")) if p)
    return env


def _oriented_faces(scene: Scene, origins: np.ndarray) -> np.ndarray:
    """(F, 3) faces, each wound so its normal faces the mean camera centre."""
    tri = scene.vertices[scene.faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    to_cam = origins.mean(axis=0) - tri.mean(axis=1)
    flip = np.einsum("fc,fc->f", normal, to_cam) < 0
    faces = scene.faces.copy()
    faces[flip] = faces[flip][:, ::-1]
    return faces


def _write_obj(path: Path, scene: Scene, faces: np.ndarray) -> None:
    """OBJ with per-vertex uv as given (MeshLab's texture then has row 0 at v = 1)."""
    lines = [f"v {x:.7g} {y:.7g} {z:.7g}" for x, y, z in scene.vertices]
    lines += [f"vt {u:.7g} {v:.7g}" for u, v in scene.uv]
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in faces + 1]
    path.write_text("\n".join(lines) + "\n")


def _write_project(path: Path, mesh_file: str, views: list[View], images: list[str]) -> None:
    rasters = []
    for (cam, _, _), img in zip(views, images):
        attrs = " ".join(f"{k}={quoteattr(v)}" for k, v in to_meshlab(cam).items())
        rasters.append(f' <MLRaster label={quoteattr(cam.name)}>\n  <VCGCamera {attrs}/>\n'
                       f'  <Plane semantic="1" fileName={quoteattr(img)}/>\n </MLRaster>')
    ident = "1 0 0 0 \n0 1 0 0 \n0 0 1 0 \n0 0 0 1 \n"
    path.write_text(
        "<!DOCTYPE MeshLabDocument>\n<MeshLabProject>\n <MeshGroup>\n"
        f"  <MLMesh label=\"mesh\" filename={quoteattr(mesh_file)}>\n   <MLMatrix44>\n{ident}</MLMatrix44>\n  </MLMesh>\n"
        " </MeshGroup>\n <RasterGroup>\n" + "\n".join(rasters) + "\n </RasterGroup>\n</MeshLabProject>\n")


def bake_meshlab(
    scene: Scene, views: list[View], size: int, deptheta: float | None = None, timeout_s: float = 600.0
) -> tuple[dict[str, np.ndarray], float]:
    """Bake the views' maps with MeshLab into (size, size) atlases.

    Args:
        scene: the scene with its UV atlas (uv: v = 0 is the atlas' top row).
        views: (camera, depth, maps) as for :func:`~mi_pipeline.atlas.bake.bake`; depth is unused.
        size: atlas resolution in texels.
        deptheta: MeshLab's visibility depth tolerance in meters; None = 0.5% of the
            scene's bounding-box diagonal (its default 0.5 leaks across occlusions).
    Returns:
        maps by name (basecolor (S, S, 3) linear, roughness and metallic (S, S)) in our
        convention (row 0 is v = 0), and the seconds MeshLab's filter took in total.
    Raises:
        ImportError: pymeshlab (or the Qt platform plugins) is not installed.
    """
    _find_packages()
    if scene.uv is None:
        raise ValueError("bake_meshlab needs a scene with a UV atlas")
    names = [k for k in MAP_CHANNELS if all(k in v[2] for v in views)]
    if not views or not names:
        raise ValueError("bake_meshlab needs views sharing basecolor / roughness / metallic maps")
    lo, hi = scene.bbox
    theta = float(deptheta) if deptheta is not None else 0.005 * float(np.linalg.norm(hi - lo))
    xvfb = None
    display = os.environ.get("DISPLAY")
    with tempfile.TemporaryDirectory(prefix="mi_meshlab_") as tmp:
        d = Path(tmp)
        _write_obj(d / "mesh.obj", scene, _oriented_faces(scene, np.stack([v[0].origin for v in views])))
        bakes = []
        for k in names:
            images = []
            for cam, _, maps in views:
                a = np.asarray(maps[k], np.float32)
                a = linear_to_srgb(a) if k == "basecolor" else np.repeat(a[..., None], 3, axis=-1)
                images.append(f"{k}_{cam.name}.png")
                write_png(d / images[-1], a)
            _write_project(d / f"{k}.mlp", "mesh.obj", views, images)
            bakes.append({"project": str(d / f"{k}.mlp"), "out": str(d / f"out_{k}.png")})
        job = {"texsize": int(size), "deptheta": theta, "bakes": bakes, "result": str(d / "result.json")}
        (d / "job.json").write_text(json.dumps(job))
        try:
            if not display:
                xvfb, display = _start_xvfb()
            proc = subprocess.run([sys.executable, "-m", "mi_pipeline.atlas.meshlab_child", str(d / "job.json")],
                                  env=meshlab_env(display), cwd=tmp, capture_output=True, text=True, timeout=timeout_s)
        finally:
            if xvfb is not None:
                xvfb.terminate()
                xvfb.wait()
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            raise RuntimeError(f"MeshLab bake failed (exit {proc.returncode}): {' | '.join(tail)}")
        seconds = float(sum(json.loads((d / "result.json").read_text())["seconds"]))
        out = {}
        for k, b in zip(names, bakes):
            # MeshLab writes the OBJ convention (row 0 is v = 1): flip to ours.
            img = read_png(b["out"])[::-1, :, :3]
            out[k] = srgb_to_linear(img) if k == "basecolor" else np.ascontiguousarray(img.mean(axis=-1))
        return out, seconds
