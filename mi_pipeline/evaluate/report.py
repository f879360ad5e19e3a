"""RUN/report.html and its images in RUN/report/: thumbnails linking to full-size files, and a 3D view.

Thumbnails are JPEG files in ``report/thumbs/``; each links to the full-size image, the run's
own PNG where there is one (``views/NN/rgb.png``, ``atlas/...``) or one made here in
``report/full/`` (depth, GT maps, error heat maps; grey ones PNG, colour ones JPEG). The 3D view is the vendored
``@google/model-viewer`` (copied into ``report/``) showing ``export/scene.glb`` and, where the
run has ground truth, ``export/gt.glb``, under its built-in neutral environment light, with
one map at a time shown flat (as emissive colour, unlit). Browsers refuse to load a glb from
a ``file://`` page (``mi-pipeline view RUN`` serves the folder over http instead).
"""

from __future__ import annotations

import html
import json
import shutil
from pathlib import Path

import numpy as np

from mi_pipeline.atlas.stage import seen_note
from mi_pipeline.camera import Camera
from mi_pipeline.io.cameras import read_cameras_file
from mi_pipeline.io.images import linear_to_srgb, read_exr, read_png, to_uint8, write_png
from mi_pipeline.io.rundir import RunDir

ASSETS = "report"
THUMB_PX = 128
# |pred - GT| at or above this shows as the heat map's brightest colour.
HEAT_MAX = 0.5
# Anchors of the heat map's colour ramp (black, purple, red, orange, pale yellow), evenly spaced over [0, HEAT_MAX].
HEAT_RAMP = np.array([[0, 0, 0], [87, 16, 110], [188, 55, 84], [249, 142, 9], [252, 255, 164]], np.float32) / 255.0
VIEWER_JS = Path(__file__).parent / "vendor" / "model-viewer.min.js"
MAPS = ("basecolor", "roughness", "metallic")


def heat_colours(err: np.ndarray) -> np.ndarray:
    """(H, W) absolute error -> (H, W, 3) colours in [0, 1] along :data:`HEAT_RAMP` (0 black, ``HEAT_MAX`` pale yellow)."""
    t = np.clip(np.asarray(err, np.float32) / HEAT_MAX, 0.0, 1.0) * (len(HEAT_RAMP) - 1)
    xs = np.arange(len(HEAT_RAMP))
    return np.stack([np.interp(t, xs, HEAT_RAMP[:, c]) for c in range(3)], axis=-1).astype(np.float32)


def abs_error(pred: np.ndarray, gt: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(H, W) |pred - GT| (mean over colour channels), 0 where ``mask`` (H, W) is False."""
    d = np.abs(np.asarray(pred, np.float32) - np.asarray(gt, np.float32))
    return np.where(mask, d.mean(axis=-1) if d.ndim == 3 else d, 0.0).astype(np.float32)


class _Images:
    """Writes thumbnails (and full-size PNGs of arrays) under ``folder``/report/ and returns their table cells."""

    def __init__(self, run: RunDir, folder: Path) -> None:
        self.run, self.folder = run, folder
        for sub in ("thumbs", "full"):
            (folder / ASSETS / sub).mkdir(parents=True, exist_ok=True)

    def _cell(self, image: np.ndarray, full: str, name: str, width: int) -> str:
        from PIL import Image

        im = Image.fromarray(to_uint8(image) if image.dtype.kind == "f" else image)
        im.thumbnail((width, width), Image.Resampling.LANCZOS)
        thumb = f"{ASSETS}/thumbs/{name}.jpg"
        im.convert("RGB").save(self.folder / thumb, quality=85)
        return (f'<td><a href="{html.escape(full)}"><img src="{html.escape(thumb)}" width="{im.width}" '
                f'height="{im.height}" alt="{html.escape(name)}"></a></td>')

    def file(self, rel: str, name: str, width: int = THUMB_PX) -> str:
        """A cell for the run's own PNG ``rel`` (relative to RUN); a dash when it is missing."""
        path = self.run.root / rel
        if not path.is_file():
            return "<td class=na>–</td>"
        return self._cell(read_png(path, as_float=False), rel, name, width)

    def array(self, image: np.ndarray, name: str, width: int = THUMB_PX) -> str:
        """A cell for an (H, W) or (H, W, 3) image in [0, 1], written full size to report/full/: grey as PNG, colour as JPEG.

        Colour images here (GT basecolor, heat maps) are for looking at; JPEG keeps them a fifth of a PNG's size.
        """
        from PIL import Image

        a = np.asarray(image, np.float32)
        full = f"{ASSETS}/full/{name}.{'jpg' if a.ndim == 3 else 'png'}"
        if a.ndim == 3:
            Image.fromarray(to_uint8(a)).save(self.folder / full, quality=90)
        else:
            write_png(self.folder / full, a)
        return self._cell(a, full, name, width)


def viewer_camera(cam: Camera, depth: np.ndarray) -> str:
    """model-viewer attributes opening the 3D view at ``cam`` (the run's first view, Y up, meters): its orbit
    (azimuth from +Z towards +X, polar angle from +Y, radius) about the point on its axis at the (H, W) camera-z
    ``depth`` of its centre pixel (the view's median depth where that pixel is empty, 1 m in an empty view), and
    its vertical field of view. The orbit may come as close as it likes: inside a room the view stands inside its walls."""
    h, w = depth.shape
    z = float(depth[h // 2, w // 2])
    if not z > 0:
        z = float(np.median(depth[depth > 0])) if (depth > 0).any() else 1.0
    target = cam.origin + cam.forward * z
    x, y, zz = cam.origin - target
    theta, phi = np.degrees(np.arctan2(x, zz)), np.degrees(np.arccos(np.clip(y / z, -1.0, 1.0)))
    fov = cam.fov_y_deg
    return (f'camera-orbit="{theta:.3f}deg {phi:.3f}deg {z:.4f}m" camera-target="{target[0]:.4f}m {target[1]:.4f}m '
            f'{target[2]:.4f}m" field-of-view="{fov:.2f}deg" max-field-of-view="{max(fov, 45.0):.2f}deg" '
            'min-camera-orbit="auto auto 0m"')


def _viewer(run: RunDir, has_gt: bool, folder: Path) -> str:
    """The 3D view: model-viewer with switches between atlases and maps, its state recorded on <body> for tests."""
    shutil.copyfile(VIEWER_JS, folder / ASSETS / VIEWER_JS.name)
    # scene.glb carries the refined atlas when the refine stage ran.
    pred = "refine" if run.stage_info("refine") else "atlas"
    atlases = {"pred": {"glb": "export/scene.glb", **{k: f"{pred}/{k}.png" for k in MAPS}}}
    if has_gt and (run.root / "export" / "gt.glb").is_file():
        atlases["gt"] = {"glb": "export/gt.glb", **{k: f"gt/{k}.png" for k in MAPS}}
    labels = {"pred": "predicted", "gt": "ground truth"}
    atlas_buttons = "".join(f'<button data-atlas="{a}">{labels[a]} atlas</button>' for a in atlases)
    map_buttons = "".join(f'<button data-map="{m}">{m}</button>' for m in ("pbr", *MAPS))
    first = read_cameras_file(run.cameras_path)[0]
    camera = viewer_camera(first, read_exr(run.view_dir(first.name) / "depth.exr"))
    return f"""<h2>3D</h2>
<script type="module" src="{ASSETS}/{VIEWER_JS.name}"></script>
<model-viewer id="mv" camera-controls environment-image="neutral" exposure="1" {camera}
 interaction-prompt="none" style="width:720px;height:480px;background:#222"></model-viewer>
<p class=switch>{atlas_buttons} &nbsp; {map_buttons}</p>
<p id="viewer-note" class=na>pbr: the atlas under an environment light; one map: that map alone, unlit. Drag to turn, scroll to zoom.</p>
<script>
const ATLASES = {json.dumps(atlases)};
const mv = document.getElementById('mv'), note = document.getElementById('viewer-note');
const q = new URLSearchParams(location.search);
const state = {{atlas: ATLASES[q.get('atlas')] ? q.get('atlas') : 'pred', map: q.get('map') || 'pbr'}};
let original = null;
function mark(status) {{
  Object.assign(document.body.dataset, {{viewer: status, atlas: state.atlas, map: state.map}});
  for (const b of document.querySelectorAll('.switch button'))
    b.classList.toggle('on', b.dataset.atlas === state.atlas || b.dataset.map === state.map);
}}
async function apply() {{
  mark('loading');
  const glb = ATLASES[state.atlas].glb;
  if (mv.getAttribute('src') !== glb) {{ mv.setAttribute('src', glb); return; }}
  if (!mv.loaded) return;
  const mat = mv.model.materials[0], pbr = mat.pbrMetallicRoughness;
  // The glb's own textures and factors, kept to go back to the full PBR view.
  if (!original || original.glb !== glb) original = {{glb, base: pbr.baseColorTexture.texture,
    mr: pbr.metallicRoughnessTexture.texture, metal: pbr.metallicFactor, rough: pbr.roughnessFactor}};
  if (state.map === 'pbr') {{
    pbr.baseColorTexture.setTexture(original.base); pbr.setBaseColorFactor([1, 1, 1, 1]);
    pbr.metallicRoughnessTexture.setTexture(original.mr);
    pbr.setMetallicFactor(original.metal); pbr.setRoughnessFactor(original.rough);
    mat.emissiveTexture.setTexture(null); mat.setEmissiveFactor([0, 0, 0]);
  }} else {{
    // One map alone: black, rough, non-metal surface emitting the map's image (shown as stored).
    const tex = await mv.createTexture(ATLASES[state.atlas][state.map]);
    pbr.baseColorTexture.setTexture(null); pbr.setBaseColorFactor([0, 0, 0, 1]);
    pbr.metallicRoughnessTexture.setTexture(null); pbr.setMetallicFactor(0); pbr.setRoughnessFactor(1);
    mat.emissiveTexture.setTexture(tex); mat.setEmissiveFactor([1, 1, 1]);
  }}
  mark('ready');
}}
mv.addEventListener('load', apply);
mv.addEventListener('error', () => {{
  mark('error');
  note.textContent = 'The 3D view could not load ' + ATLASES[state.atlas].glb +
    ': browsers refuse files from a file:// page; open this report with `mi-pipeline view RUN`.';
}});
for (const b of document.querySelectorAll('.switch button'))
  b.addEventListener('click', () => {{ Object.assign(state, b.dataset.atlas ? {{atlas: b.dataset.atlas}} : {{map: b.dataset.map}}); apply(); }});
apply();
</script>"""


def write_report(run: RunDir, mt: dict, folder: Path, evaluate_seconds: float) -> Path:
    """Write ``folder``/report.html and ``folder``/report/ of ``run`` with the evaluation ``mt`` (flicker.png read from ``folder``).

    The page shows what the evaluation scored: the current views, atlas and relit frames.
    """
    from mi_pipeline.io.views import read_gbuffers, read_gt, read_maps

    m = run.manifest()
    img = _Images(run, folder)
    parts = ["<!doctype html><html><head><meta charset=utf-8><title>mi_pipeline report</title><style>",
             "body{font-family:sans-serif;margin:2em;background:#fafafa}td{padding:2px;text-align:center;font-size:12px}",
             "table.m td,table.m th{border:1px solid #ccc;padding:4px 8px}img{display:block}.na{color:#888}",
             ".switch button{margin:2px;padding:4px 10px}.switch button.on{background:#335;color:#fff}</style></head><body>",
             f"<h1>mi_pipeline — {html.escape(str(run.root.name))}</h1>"]
    sc = mt["scored"]
    atlas_txt = f", atlas {sc['atlas']['backend']} {sc['atlas']['size']}²" if sc["atlas"] else ""
    parts.append(f"<p>generator <b>{html.escape(str(sc['generator']))}</b>, prompt “{html.escape(str(sc['prompt']))}”, "
                 f"predictor <b>{html.escape(str(sc['predictor']))}</b>{html.escape(atlas_txt)}</p>")
    if sc["atlas"] and (run.root / "export" / "scene.glb").is_file():
        parts.append(_viewer(run, sc["has_gt"], folder))
    heads = ["view", "depth", "lineart", "generated", "known"] + [h for k in MAPS for h in (k, "GT")]
    if sc["has_gt"]:
        heads += [f"|{k} − GT|" for k in MAPS]
    # Which cameras the views are (runs written before the views stage recorded it say nothing).
    schedule = m["stages"]["views"].get("schedule")
    said = "" if schedule is None else (f"<p class=na>{len(run.view_names())} views, "
                                        + ("as given" if schedule == "given" else f"the {schedule} schedule") + "</p>")
    parts.append("<h2>Views</h2>" + said + (f"<p class=na>error heat maps: |pred − GT| of the stored values (basecolor linear, "
                                            f"mean over RGB), black 0 to pale yellow ≥ {HEAT_MAX}</p>" if sc["has_gt"] else "")
                 + "<table><tr>" + "".join(f"<th>{h}</th>" for h in heads) + "</tr>")
    for name in run.view_names():
        d, rel = run.view_dir(name), f"views/{name}"
        depth = read_exr(d / "depth.exr")
        row = [f"<tr><td>{name}</td>", img.array(np.where(depth > 0, 1.0 - depth / max(depth.max(), 1e-6), 0.0), f"{name}_depth")]
        row += [img.file(f"{rel}/{f}.png", f"{name}_{f}") for f in ("contour", "rgb", "known")]
        gt = read_gt(d)
        for k in MAPS:
            row.append(img.file(f"{rel}/{k}.png", f"{name}_{k}"))
            if gt is None:
                row.append("<td class=na>–</td>")
            else:
                row.append(img.array(linear_to_srgb(gt[k]) if k == "basecolor" else gt[k], f"{name}_gt_{k}"))
        if gt is not None:
            pred, mask = read_maps(d), read_gbuffers(d).mask
            row += [img.array(heat_colours(abs_error(pred[k], gt[k], mask)), f"{name}_err_{k}") for k in MAPS]
        parts.append("".join(row) + "</tr>")
    parts.append("</table>")
    if sc["atlas"]:
        unseen = (run.stage_info("bake").get("stats") or {}).get("unseen_fraction")
        seen = "" if unseen is None else f"<p class=na>{seen_note(unseen)}</p>"
        parts.append(f"<h2>Atlas</h2>{seen}<table><tr>" + "".join(f"<th>{k}</th>" for k in MAPS)
                     + "".join(f"<th>GT {k}</th>" for k in MAPS if sc["has_gt"]) + "</tr><tr>")
        parts += [img.file(f"atlas/{k}.png", f"atlas_{k}", 256) for k in MAPS]
        if sc["has_gt"]:
            parts += [img.file(f"gt/{k}.png", f"gt_{k}", 256) for k in MAPS]
        if run.stage_info("refine"):
            parts.append("</tr><tr>" + "".join(img.file(f"refine/{k}.png", f"refine_{k}", 256) for k in MAPS)
                         + "<td colspan=3>↑ baked, ← refined (refine stage)</td>")
        parts.append("</tr></table>")
    if run.stage_info("relight"):
        parts.append("<h2>Relit</h2><table><tr>")
        for f in [p for p in run.stage_info("relight")["files"] if p.startswith(("relit/light_", "relit/envmap_"))][::4]:
            parts.append(img.file(f, Path(f).stem, 192))
        parts.append("</tr></table>")
        for vid in sorted((run.root / "relit").glob("turntable_*.mp4")):
            parts.append(f'<p>{vid.stem}</p><video controls loop muted width="640" src="relit/{vid.name}"></video>')
    if "mean" in mt:
        parts.append(f"<h2>Accuracy ({html.escape(str(sc['predictor']))})</h2><table class=m><tr><th>map</th><th>PSNR</th><th>SSIM</th><th>LPIPS</th></tr>")
        for k, v in mt["mean"].items():
            cells = ["n/a" if v[x] is None else f"{v[x]:.3f}" for x in ("psnr", "ssim", "lpips")]
            parts.append(f"<tr><td>{k}</td>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
        parts.append("</table>")
    else:
        parts.append("<p>No ground truth for this generation: accuracy is not measured.</p>")
    if "atlas" in mt:
        scored = [("atlas", "baked")] + ([("refined_atlas", "refined")] if "refined_atlas" in mt else [])
        parts.append("<h3>Atlas at novel views</h3><table class=m><tr><th>map</th>"
                     + "".join(f"<th>{label} PSNR</th><th>{label} SSIM</th>" for _, label in scored) + "</tr>")
        for k in MAPS:
            cells = ["n/a" if mt[key][k][x] is None else f"{mt[key][k][x]:.3f}" for key, _ in scored for x in ("psnr", "ssim")]
            parts.append(f"<tr><td>{k}</td>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
        parts.append("</table>")
    if "flicker" in mt:
        names = list(mt["flicker"])
        parts.append("<h3>Consistency: flicker along a fly-through (mean FLIP of warped t vs t + 1)</h3>"
                     "<table class=m><tr><th>map</th>" + "".join(f"<th>{html.escape(n)}</th>" for n in names) + "</tr>")
        for k in next(iter(mt["flicker"].values())):
            parts.append(f"<tr><td>{k}</td>" + "".join(f"<td>{mt['flicker'][n][k]['mean']:.4f}</td>" for n in names) + "</tr>")
        parts.append("</table><p>gt: the same path over the GT atlas, the measurement's resampling floor.</p>")
        parts.append('<p><img src="flicker.png" width="720" alt="flicker per frame pair"></p>')
    if "flicker_skipped" in mt:
        parts.append(f"<h3>Consistency</h3><p>{html.escape(mt['flicker_skipped'])}</p>")
    if "relit" in mt:
        r = mt["relit"]
        parts.append(f"<p>relit vs GT: PSNR {r['psnr']:.2f} dB, FLIP {r['flip']:.4f} over {r['frames']} frames</p>")
    parts.append("<h2>Stage timings</h2><table class=m><tr><th>stage</th><th>seconds</th></tr>")
    for k, v in m.get("stages", {}).items():
        if k != "evaluate" and v.get("status") == "done":
            parts.append(f"<tr><td>{k}</td><td>{v['seconds']:.1f}</td></tr>")
    parts.append(f"<tr><td>evaluate (this report)</td><td>{evaluate_seconds:.1f}</td></tr>")
    # On load the page records how many of its images failed to decode (checked by the tests).
    parts.append("</table><script>window.addEventListener('load',()=>{const bad=[...document.images]"
                 ".filter(i=>!i.complete||i.naturalWidth===0).length;document.body.dataset.brokenImages=bad;"
                 "document.body.dataset.images=document.images.length;});</script></body></html>")
    out = Path(folder) / "report.html"
    out.write_text("\n".join(parts))
    return out
