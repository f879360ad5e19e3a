"""RUN/report.html: one self-contained page (images inlined as base64 PNG / MP4)."""

from __future__ import annotations

import base64
import html
from pathlib import Path

import numpy as np

from mi_pipeline.io.images import linear_to_srgb, read_exr, write_png
from mi_pipeline.io.rundir import RunDir


def _img(path: Path, width: int = 140) -> str:
    if not path.is_file():
        return "<td class=na>–</td>"
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<td><img src="data:image/png;base64,{data}" width="{width}" alt="{html.escape(path.name)}"></td>'


def _png_of(array: np.ndarray, tmp: Path, name: str) -> Path:
    p = tmp / name
    write_png(p, array)
    return p


def write_report(run: RunDir, mt: dict, folder: Path, evaluate_seconds: float) -> Path:
    """Write ``folder``/report.html of ``run`` with the evaluation ``mt`` (flicker.png read from ``folder``).

    The page shows what the evaluation scored: the current views, atlas and relit frames.
    """
    import tempfile

    m = run.manifest()
    parts = ["<!doctype html><html><head><meta charset=utf-8><title>mi_pipeline report</title><style>",
             "body{font-family:sans-serif;margin:2em;background:#fafafa}td{padding:2px;text-align:center;font-size:12px}",
             "table.m td,table.m th{border:1px solid #ccc;padding:4px 8px}img{display:block}.na{color:#aaa}</style></head><body>",
             f"<h1>mi_pipeline — {html.escape(str(run.root.name))}</h1>"]
    sc = mt["scored"]
    atlas_txt = f", atlas {sc['atlas']['backend']} {sc['atlas']['size']}²" if sc["atlas"] else ""
    parts.append(f"<p>generator <b>{html.escape(str(sc['generator']))}</b>, prompt “{html.escape(str(sc['prompt']))}”, "
                 f"predictor <b>{html.escape(str(sc['predictor']))}</b>{html.escape(atlas_txt)}</p>")
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        parts.append("<h2>Views</h2><table><tr><th>view</th><th>depth</th><th>lineart</th><th>generated</th><th>known</th>"
                     "<th>basecolor</th><th>GT</th><th>roughness</th><th>GT</th><th>metallic</th><th>GT</th></tr>")
        for name in run.view_names():
            d = run.view_dir(name)
            row = [f"<tr><td>{name}</td>"]
            depth = read_exr(d / "depth.exr")
            row.append(_img(_png_of(np.where(depth > 0, 1.0 - depth / max(depth.max(), 1e-6), 0.0), tmp, f"{name}_d.png")))
            for f in ("contour.png", "rgb.png", "known.png", "basecolor.png"):
                row.append(_img(d / f))
            gt = d / "gt_basecolor.exr"
            row.append(_img(_png_of(linear_to_srgb(read_exr(gt)), tmp, f"{name}_gb.png")) if gt.is_file() else "<td class=na>–</td>")
            for k in ("roughness", "metallic"):
                row.append(_img(d / f"{k}.png"))
                g = d / f"gt_{k}.exr"
                row.append(_img(_png_of(read_exr(g), tmp, f"{name}_g{k}.png")) if g.is_file() else "<td class=na>–</td>")
            parts.append("".join(row) + "</tr>")
        parts.append("</table>")
        atlas = run.root / "atlas"
        if sc["atlas"]:
            parts.append("<h2>Atlas</h2><table><tr><th>basecolor</th><th>roughness</th><th>metallic</th><th>GT basecolor</th></tr><tr>")
            parts += [_img(atlas / f, 256) for f in ("basecolor.png", "roughness.png", "metallic.png")]
            parts.append((_img(run.root / "gt" / "basecolor.png", 256) if sc["has_gt"] else "<td class=na>–</td>")
                         + "</tr></table>")
        relit = run.root / "relit"
        if run.stage_info("relight"):
            parts.append("<h2>Relit</h2><table><tr>")
            for f in [p for p in run.stage_info("relight")["files"] if p.startswith(("relit/light_", "relit/envmap_"))][::4]:
                parts.append(_img(run.root / f, 192))
            parts.append("</tr></table>")
            for vid in sorted(relit.glob("turntable_*.mp4")):
                data = base64.b64encode(vid.read_bytes()).decode()
                parts.append(f'<p>{vid.stem}</p><video controls loop muted width="640" src="data:video/mp4;base64,{data}"></video>')
    if "mean" in mt:
        parts.append(f"<h2>Accuracy ({html.escape(str(sc['predictor']))})</h2><table class=m><tr><th>map</th><th>PSNR</th><th>SSIM</th><th>LPIPS</th></tr>")
        for k, v in mt["mean"].items():
            cells = ["n/a" if v[x] is None else f"{v[x]:.3f}" for x in ("psnr", "ssim", "lpips")]
            parts.append(f"<tr><td>{k}</td>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
        parts.append("</table>")
    else:
        parts.append("<p>No ground truth for this generation: accuracy is not measured.</p>")
    if "atlas" in mt:
        parts.append("<h3>Atlas at novel views</h3><table class=m><tr><th>map</th><th>PSNR</th><th>SSIM</th></tr>")
        for k, v in mt["atlas"].items():
            cells = ["n/a" if v[x] is None else f"{v[x]:.3f}" for x in ("psnr", "ssim")]
            parts.append(f"<tr><td>{k}</td>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
        parts.append("</table>")
    if "flicker" in mt:
        names = list(mt["flicker"])
        parts.append("<h3>Consistency: flicker along a fly-through (mean FLIP of warped t vs t + 1)</h3>"
                     "<table class=m><tr><th>map</th>" + "".join(f"<th>{html.escape(n)}</th>" for n in names) + "</tr>")
        for k in next(iter(mt["flicker"].values())):
            parts.append(f"<tr><td>{k}</td>" + "".join(f"<td>{mt['flicker'][n][k]['mean']:.4f}</td>" for n in names) + "</tr>")
        parts.append("</table><p>gt: the same path over the GT atlas, the measurement's resampling floor.</p>")
        parts.append("<table><tr>" + _img(folder / "flicker.png", 720) + "</tr></table>")
    if "relit" in mt:
        r = mt["relit"]
        psnr_txt = "n/a" if r["psnr"] is None else f"{r['psnr']:.2f} dB"
        parts.append(f"<p>relit vs GT: PSNR {psnr_txt}, FLIP {r['flip']:.4f} over {r['frames']} frames</p>")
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
