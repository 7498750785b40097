"""Write a benchmark's tables (Markdown, CSV, JSON), SVG plots and a self-contained ``index.html``.

Everything the page shows is a local file beside it (thumbnails, SVG plots); it loads nothing from the network.
Files written under ``out/``: ``results.md``, ``summary.csv``, ``scenes.csv`` (headline columns),
``metrics.csv`` (every metric, one row per scene, method and region), ``results.json``, ``plots/*.svg``,
``index.html``. They appear together or not at all (:func:`stereodepth.io.staged_outputs`): a failure while
writing them leaves an earlier report as it was. Each scene's section shows its thumbnails, every method's paper
figure (error map with its colour bar) and, for calibrated scenes, the first method's cloud in the 3D viewer
(``<method>_view.html``, embedded in an ``<iframe>``).
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from html import escape
from pathlib import Path

from ..io.atomic import staged_outputs
from ..viz import svg
from .runner import BenchResult, safe_name
from .tables import long_rows, markdown, scene_rows, summary_rows, timing_rows, to_csv, value


def _by_dataset(records: list[dict]) -> dict[str, list[dict]]:
    groups: dict[str, list[dict]] = defaultdict(list)
    for r in records:
        groups[r["dataset"]].append(r)
    return dict(groups)


def _headline(recs: list[dict]) -> tuple[str, str, str]:
    """(label, region, key) of the per-scene bar chart of a dataset."""
    if recs[0]["kind"] == "kitti":
        return "D1 all %", "all", "d1_all_all"
    if all("nonocc" in r["regions"] for r in recs):
        return "bad2 nonocc %", "nonocc", "bad2"
    return "bad2 all %", "all", "bad2"


def _curve_region(recs: list[dict]) -> str:
    return "nonocc" if all("nonocc" in r["curve"] for r in recs) else "all"


def plots(records: list[dict], methods: list[str]) -> dict[str, str]:
    """SVG text of every plot, by file name: ``curve_<dataset>.svg``, ``scenes_<dataset>.svg``, ``runtime.svg``."""
    out = {}
    for dataset, recs in _by_dataset(records).items():
        region = _curve_region(recs)
        series = {}
        for m in methods:
            mrecs = [r for r in recs if r["method"] == m]
            if not mrecs:
                continue
            ts = mrecs[0]["curve"]["thresholds"]
            ys = [sum(r["curve"][region][i] for r in mrecs) / len(mrecs) for i in range(len(ts))]
            series[m] = (ts, ys)
        out[f"curve_{safe_name(dataset)}.svg"] = svg.line_chart(
            series, f"{dataset}: error vs threshold ({region}, mean of {len(recs) // max(1, len(series))} scenes)",
            "threshold t (px)", "% invalid or error > t")
        label, hregion, key = _headline(recs)
        scenes = list(dict.fromkeys(r["scene"] for r in recs))
        table = {(r["scene"], r["method"]): value(r, hregion, key) for r in recs}
        bars = {m: [table.get((s, m), math.nan) for s in scenes] for m in methods if any(r["method"] == m for r in recs)}
        out[f"scenes_{safe_name(dataset)}.svg"] = svg.bar_chart(scenes, bars, f"{dataset}: {label} per scene", label)
    timing = timing_rows(records)
    out["runtime.svg"] = svg.hbar_chart([t["method"] for t in timing], [t["mean s"] for t in timing],
                                        "runtime: mean seconds per scene", "seconds")
    return out


def markdown_report(result: BenchResult, command: str | None = None) -> str:
    """The Markdown tables: aggregate per dataset and method, timing per method, then every scene."""
    parts = ["# stereodepth bench results\n"]
    if command:
        parts.append(f"Command: `{command}`\n")
    parts.append("Methods: " + ", ".join(f"`{m.name}` ({m.spec})" for m in result.methods) + "\n")
    summary = summary_rows(result.records)
    for kind, title in (("middlebury", "Middlebury-style sets (SDK semantics)"), ("kitti", "KITTI (devkit D1)")):
        rows = [row for row in summary if _kind_of(result.records, row["dataset"]) == kind]
        if rows:
            parts.append(f"## Aggregate: {title}\n\n" + markdown(rows))
    parts.append("## Time per method\n\n" + markdown(timing_rows(result.records)))
    for dataset, recs in _by_dataset(result.records).items():
        parts.append(f"## Per scene: {dataset}\n\n" + markdown(scene_rows(recs)))
    return "\n".join(parts)


def _kind_of(records: list[dict], dataset: str) -> str:
    return next(r["kind"] for r in records if r["dataset"] == dataset)


def _html_table(rows: list[dict], row_attr=None) -> str:
    if not rows:
        return "<p>no rows</p>"
    keys = list(rows[0])
    head = "".join(f"<th>{escape(k)}</th>" for k in keys)
    body = []
    for r in rows:
        attr = row_attr(r) if row_attr else ""
        cells = "".join(f"<td>{escape(_fmt(r.get(k)))}</td>" for k in keys)
        body.append(f"<tr{attr}>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _fmt(v) -> str:
    if isinstance(v, float):
        return "—" if math.isnan(v) else f"{v:.2f}"
    return "" if v is None else str(v)


def _img(src: str, alt: str, cls: str = "thumb") -> str:
    return (f'<img class="{cls}" src="{escape(src)}" alt="{escape(alt)}" loading="eager" '
            f'onerror="this.classList.add(\'broken\')">')


CSS = """body{font-family:sans-serif;margin:1.5em;color:#222}table{border-collapse:collapse;margin:.5em 0 1.5em}
td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}td:first-child,td:nth-child(2),td:nth-child(3),
th{text-align:left}th{background:#f0f0f0}.scene{margin:1em 0;padding:.5em;border-top:1px solid #ccc}
.tiles{display:flex;flex-wrap:wrap;gap:6px}figure{margin:0}figcaption{font-size:12px}.thumb{max-width:320px}
img.broken{outline:3px solid red}.plot{max-width:100%}code{background:#f4f4f4}.paper{max-width:100%}
iframe.viewer{width:100%;max-width:960px;height:560px;border:1px solid #ccc}"""


def html_report(result: BenchResult, plot_files: list[str], command: str | None = None) -> str:
    """``index.html``: summary and timing tables, the plots, every scene's row and its thumbnails."""
    recs = result.records
    summary = summary_rows(recs)
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             "<title>stereodepth bench report</title>", f"<style>{CSS}</style></head><body>",
             "<h1>stereodepth bench report</h1>"]
    if command:
        parts.append(f"<p>Command: <code>{escape(command)}</code></p>")
    parts.append("<p>Methods: " + ", ".join(f"<code>{escape(m.name)}</code> ({escape(m.spec)})"
                                            for m in result.methods) + "</p>")
    parts.append("<p>Middlebury-style sets are scored like MiddEval3's evaldisp (estimates clipped to [0, ndisp], "
                 "invalid pixels counted in invalid/totbad only, errors averaged over valid pixels); KITTI with "
                 "the devkit's D1 (&gt; 3 px and &gt; 5 %), All numbers after background interpolation. "
                 "Aggregates are plain means over scenes.</p>")
    for kind, title in (("middlebury", "Aggregate: Middlebury-style sets"), ("kitti", "Aggregate: KITTI")):
        rows = [row for row in summary if _kind_of(recs, row["dataset"]) == kind]
        if rows:
            parts.append(f"<h2>{title}</h2>" + _html_table(rows))
    parts.append("<h2>Time per method</h2>" + _html_table(timing_rows(recs)))
    parts.append("<h2>Plots</h2>")
    parts += [f'<p>{_img("plots/" + name, name, "plot")}</p>' for name in plot_files]
    parts.append("<h2>Per scene</h2>")
    parts.append(_html_table(scene_rows(recs), lambda r: f' class="scene-row" data-scene="{escape(r["dataset"])}/'
                                                         f'{escape(r["scene"])}" data-method="{escape(r["method"])}"'))
    parts.append("<h2>Scenes</h2>")
    by_scene: dict[str, list[dict]] = defaultdict(list)
    for r in recs:
        by_scene[r["key"]].append(r)
    for key, srecs in by_scene.items():
        first = srecs[0]
        tiles = [f"<figure>{_img(first['files']['left'], key + ' left')}<figcaption>left</figcaption></figure>",
                 f"<figure>{_img(first['files']['gt'], key + ' ground truth')}<figcaption>ground truth "
                 f"(colours {first['display_range'][0]:g}..{first['display_range'][1]:g} px)</figcaption></figure>"]
        for r in srecs:
            label, region, k = _headline([r])
            tiles.append(f"<figure>{_img(r['files']['thumb'], key + ' ' + r['method'])}"
                         f"<figcaption>{escape(r['method'])}: {escape(label)} {_fmt(value(r, region, k))}, "
                         f"{r['time_s']:.2f} s</figcaption></figure>")
            tiles.append(f"<figure>{_img(r['files']['error'], key + ' ' + r['method'] + ' errors')}"
                         f"<figcaption>{escape(r['method'])} errors &gt; {r['error_threshold']:g} px "
                         f"(red), missing (blue)</figcaption></figure>")
        papers = [f"<figure>{_img(r['files']['figure'], key + ' ' + r['method'] + ' figure', 'paper')}"
                  f"<figcaption>{escape(r['method'])}: left, disparity, |error| against GT</figcaption></figure>"
                  for r in srecs if "figure" in r["files"]]
        views = [f'<iframe class="viewer" src="{escape(r["files"]["view"])}" title="{escape(key)} cloud" '
                 f'loading="lazy"></iframe><p>{escape(r["method"])}: the cloud in 3D (drag to turn)</p>'
                 for r in srecs if "view" in r["files"]]
        parts.append(f'<div class="scene" id="scene-{escape(safe_name(key))}" data-scene="{escape(key)}">'
                     f"<h3>{escape(key)} ({first['width']}x{first['height']}, disparities "
                     f"{first['min_disparity']}..{first['max_disparity']})</h3>"
                     f'<div class="tiles">{"".join(tiles)}</div>{"".join(papers)}{"".join(views)}</div>')
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def write_report(result: BenchResult, out: str | Path, command: str | None = None) -> Path:
    """Write every table, plot and ``index.html`` of ``result`` under ``out``; return the index path."""
    out = Path(out)
    methods = [m.name for m in result.methods]
    plot_svgs = plots(result.records, methods)
    texts = {"results.md": markdown_report(result, command), "summary.csv": to_csv(summary_rows(result.records)),
             "scenes.csv": to_csv(scene_rows(result.records)), "metrics.csv": to_csv(long_rows(result.records)),
             "timing.csv": to_csv(timing_rows(result.records))}
    doc = {"command": command, "methods": [{"name": m.name, "spec": m.spec, "fingerprint": m.fingerprint}
                                           for m in result.methods],
           "summary": summary_rows(result.records), "timing": timing_rows(result.records),
           "skipped": [{"path": p, "reason": why} for p, why in result.skipped], "records": result.records}
    texts["results.json"] = json.dumps(_jsonable(doc), indent=1) + "\n"
    texts["index.html"] = html_report(result, list(plot_svgs), command)
    with staged_outputs() as stage:  # the whole report, or (on a failure) the earlier one untouched
        plots_dir = stage.folder(out / "plots")
        for name, text in plot_svgs.items():
            (plots_dir / name).write_text(text, encoding="utf-8")
        for name, text in texts.items():
            stage.file(out / name).write_text(text, encoding="utf-8")
    return out / "index.html"


def _jsonable(obj):
    """NaN / inf -> None so the JSON is strict (JavaScript's JSON.parse rejects NaN)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    return obj
