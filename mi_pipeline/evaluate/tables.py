"""The benchmark's accuracy and consistency tables as Markdown, CSV and colour-coded HTML.

Rows are predictors, columns metrics, as in the paper's tables; the HTML colours each cell
on the paper's worst-to-best scale (red to green) per column, and the best value of each
column is bold in Markdown and HTML. Values come from :func:`benchmark.summarize`.
"""

from __future__ import annotations

import csv
import html
import io
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mi_pipeline.evaluate.metrics import MAP_KEYS

# The paper's cell colours, worst to best.
PALETTE = ("E0A4A4", "E4B0A9", "E9BCAE", "EEC9B3", "F3D5B8", "F7E2BD", "FCEEC2",
           "F9F2C2", "EBEBBA", "DEE5B2", "D1DEAA", "C3D7A2", "B6D09A", "A8C992")


@dataclass(frozen=True)
class Column:
    """One table column: its header, whether higher is better, and its print format."""

    header: str
    higher_is_better: bool
    fmt: str


@dataclass
class Table:
    """A titled table: columns and rows of (method, values); None means not measured."""

    title: str
    columns: list[Column]
    rows: list[tuple[str, list[float | None]]]


def accuracy_table(result: dict[str, Any]) -> Table:
    """PSNR / SSIM / LPIPS per map (basecolor scale-invariant), mean over frames and scenes."""
    cols, rows = [], []
    for key in MAP_KEYS:
        cols += [Column(f"{key} PSNR", True, ".2f"), Column(f"{key} SSIM", True, ".3f"),
                 Column(f"{key} LPIPS", False, ".3f")]
    for name, s in result["summary"].items():
        rows.append((name, [s["accuracy"][k][m] for k in MAP_KEYS for m in ("psnr", "ssim", "lpips")]))
    return Table("Accuracy", cols, rows)


def consistency_table(result: dict[str, Any]) -> Table:
    """Flicker (mean FLIP between warped frame t and frame t + 1) per map, and ms per view."""
    cols = [Column(f"{k} FLIP", False, ".4f") for k in MAP_KEYS] + [Column("ms / view", False, ".2f")]
    rows = [(name, [s["consistency"][k] for k in MAP_KEYS] + [s["ms_per_view"]]) for name, s in result["summary"].items()]
    return Table("Consistency", cols, rows)


def _fmt(v: float | None, fmt: str) -> str:
    return "n/a" if v is None else format(v, fmt)


def _scores(values: list[float | None], higher_is_better: bool) -> list[float | None]:
    """Each value's place between the column's worst (0) and best (1), linearly; None stays
    None. A column of equal values is all best."""
    sign = 1.0 if higher_is_better else -1.0
    signed = [None if v is None else sign * v for v in values]
    known = [v for v in signed if v is not None]
    lo, hi = (min(known), max(known)) if known else (0.0, 0.0)
    return [None if v is None else 1.0 if hi == lo else (v - lo) / (hi - lo) for v in signed]


def _best(values: list[float | None], higher_is_better: bool) -> set[int]:
    """Row indices holding the column's best value."""
    present = [(i, v) for i, v in enumerate(values) if v is not None]
    if not present:
        return set()
    best = (max if higher_is_better else min)(v for _, v in present)
    return {i for i, v in present if v == best}


def colour(score: float) -> str:
    """Hex colour of the paper's palette at ``score`` in [0, 1] (0 worst, 1 best), interpolated."""
    x = min(max(score, 0.0), 1.0) * (len(PALETTE) - 1)
    i = min(int(x), len(PALETTE) - 2)
    f = x - i
    a, b = (tuple(int(c[j:j + 2], 16) for j in (0, 2, 4)) for c in (PALETTE[i], PALETTE[i + 1]))
    return "".join(f"{round((1 - f) * p + f * q):02X}" for p, q in zip(a, b))


def to_markdown(table: Table) -> str:
    """A GitHub Markdown table, arrows on the headers, the best value of each column bold."""
    arrows = ["↑" if c.higher_is_better else "↓" for c in table.columns]
    lines = [f"**{table.title}**", "",
             "| method | " + " | ".join(f"{c.header} {a}" for c, a in zip(table.columns, arrows)) + " |",
             "|---|" + "---:|" * len(table.columns)]
    best = [_best([r[1][j] for r in table.rows], c.higher_is_better) for j, c in enumerate(table.columns)]
    for i, (name, values) in enumerate(table.rows):
        cells = [f"**{_fmt(v, c.fmt)}**" if i in best[j] else _fmt(v, c.fmt)
                 for j, (v, c) in enumerate(zip(values, table.columns))]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def to_csv(table: Table) -> str:
    """CSV with full-precision values; "n/a" for unmeasured values."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["method"] + [c.header.replace(" / ", "_per_").replace(" ", "_").lower() for c in table.columns])
    for name, values in table.rows:
        w.writerow([name] + ["n/a" if v is None else repr(float(v)) for v in values])
    return buf.getvalue()


def to_html(table: Table) -> str:
    """An HTML ``<table>``, each cell coloured worst (red) to best (green) within its column."""
    scores = [_scores([r[1][j] for r in table.rows], c.higher_is_better) for j, c in enumerate(table.columns)]
    best = [_best([r[1][j] for r in table.rows], c.higher_is_better) for j, c in enumerate(table.columns)]
    head = "".join(f"<th>{html.escape(c.header)} {'&uarr;' if c.higher_is_better else '&darr;'}</th>" for c in table.columns)
    body = []
    for i, (name, values) in enumerate(table.rows):
        cells = []
        for j, (v, c) in enumerate(zip(values, table.columns)):
            text = html.escape(_fmt(v, c.fmt))
            if i in best[j]:
                text = f"<b>{text}</b>"
            style = "" if scores[j][i] is None else f' style="background:#{colour(scores[j][i])}"'
            cells.append(f"<td{style}>{text}</td>")
        body.append(f"<tr><th>{html.escape(name)}</th>{''.join(cells)}</tr>")
    return (f"<h2>{html.escape(table.title)}</h2>\n<table>\n<tr><th>method</th>{head}</tr>\n"
            + "\n".join(body) + "\n</table>\n")


def _notes(result: dict[str, Any]) -> list[str]:
    """One line on the setup, and one per unavailable predictor."""
    c = result["config"]
    lines = [f"scenes: {', '.join(c['scenes'])}; {c['frames']} frames at {c['res']}² per scene, seed {c['seed']}; "
             "basecolor scale-invariant; consistency = mean FLIP of warped frame t vs frame t+1 (nothing subtracted)"]
    lines += [f"unavailable: {name} ({why})" for name, why in result["unavailable"].items()]
    return lines


def markdown_tables(result: dict[str, Any]) -> str:
    """Both tables and the notes as one Markdown document."""
    notes = "\n".join(f"- {n}" for n in _notes(result))
    return f"{to_markdown(accuracy_table(result))}\n{to_markdown(consistency_table(result))}\n{notes}\n"


def write_tables(result: dict[str, Any], out: str | Path) -> dict[str, Path]:
    """accuracy.{md,csv}, consistency.{md,csv}, tables.md and tables.html in ``out``; returns their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for table in (accuracy_table(result), consistency_table(result)):
        stem = table.title.lower()
        paths[f"{stem}_md"] = out / f"{stem}.md"
        paths[f"{stem}_md"].write_text(to_markdown(table))
        paths[f"{stem}_csv"] = out / f"{stem}.csv"
        paths[f"{stem}_csv"].write_text(to_csv(table))
    paths["md"] = out / "tables.md"
    paths["md"].write_text(markdown_tables(result))
    notes = "".join(f"<p>{html.escape(n)}</p>\n" for n in _notes(result))
    style = "table{border-collapse:collapse;font-family:sans-serif}td,th{border:1px solid #999;padding:3px 8px}td{text-align:right}"
    doc = (f"<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>mi_pipeline benchmark</title>"
           f"<style>{style}</style></head><body>\n{to_html(accuracy_table(result))}{to_html(consistency_table(result))}"
           f"{notes}</body></html>\n")
    paths["html"] = out / "tables.html"
    paths["html"].write_text(doc)
    return paths
