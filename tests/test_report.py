import csv
import io
import json
import math
import xml.etree.ElementTree as ET

import pytest

from bench_fixtures import kitti_split, legacy_scene, middlebury2014_scene
from stereodepth.bench import resolve_all, run, write_report
from stereodepth.viz import svg
from stereodepth.bench.tables import markdown, summary_rows, timing_rows


@pytest.fixture(scope="module")
def bench_out(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    root = tmp / "data"
    middlebury2014_scene(root / "Art", seed=0)
    middlebury2014_scene(root / "Bob", seed=1)
    legacy_scene(root / "tsukuba", scale=16)
    kitti_split(root / "kitti", 2012, frames=("000000",))
    out = tmp / "out"
    result = run([root], resolve_all("opencv-sgbm,opencv-bm"), out)
    index = write_report(result, out, command="stereodepth bench data")
    return result, out, index


def test_tables_and_json(bench_out):
    result, out, _ = bench_out
    summary = summary_rows(result.records)
    assert [(r["dataset"], r["method"], r["scenes"]) for r in summary] == [
        ("kitti2012", "opencv-sgbm", 1), ("kitti2012", "opencv-bm", 1), ("middlebury2001", "opencv-sgbm", 1),
        ("middlebury2001", "opencv-bm", 1), ("middlebury2014", "opencv-sgbm", 2), ("middlebury2014", "opencv-bm", 2)]
    mb = next(r for r in summary if r["dataset"] == "middlebury2014" and r["method"] == "opencv-bm")
    recs = [r for r in result.records if r["dataset"] == "middlebury2014" and r["method"] == "opencv-bm"]
    assert mb["bad2 nonocc %"] == pytest.approx(sum(r["regions"]["nonocc"]["bad2"] for r in recs) / 2)
    timing = {t["method"]: t for t in timing_rows(result.records)}
    assert timing["opencv-bm"]["scenes"] == 4
    assert timing["opencv-bm"]["total s"] == pytest.approx(sum(r["time_s"] for r in result.records
                                                               if r["method"] == "opencv-bm"))
    doc = json.loads((out / "results.json").read_text(), parse_constant=lambda c: pytest.fail(f"non-JSON {c}"))
    assert len(doc["records"]) == 8 and doc["command"] == "stereodepth bench data"
    rows = list(csv.DictReader(io.StringIO((out / "metrics.csv").read_text())))
    assert len(rows) == sum(len(r["regions"]) for r in result.records)
    assert {"bad2", "d1_all_all", "region"} <= set(rows[0]) | set(rows[-1])
    scenes = list(csv.DictReader(io.StringIO((out / "scenes.csv").read_text())))
    assert len(scenes) == 8
    md = (out / "results.md").read_text()
    for name in ("Art", "Bob", "tsukuba", "000000", "D1 noc %", "bad2 nonocc %", "Time per method"):
        assert name in md


def test_plots_are_valid_svg(bench_out):
    _, out, _ = bench_out
    names = sorted(p.name for p in (out / "plots").glob("*.svg"))
    assert names == ["curve_kitti2012.svg", "curve_middlebury2001.svg", "curve_middlebury2014.svg", "runtime.svg",
                     "scenes_kitti2012.svg", "scenes_middlebury2001.svg", "scenes_middlebury2014.svg"]
    for name in names:
        root = ET.fromstring((out / "plots" / name).read_text())
        assert root.tag.endswith("svg")
    curve = ET.fromstring((out / "plots" / "curve_middlebury2014.svg").read_text())
    assert len([e for e in curve.iter() if e.tag.endswith("polyline")]) == 2  # one line per method


def test_svg_charts_hand_cases():
    s = svg.line_chart({"a": ([0, 1, 2], [10.0, math.nan, 5.0])}, "t", "x", "y")
    root = ET.fromstring(s)
    assert len([e for e in root.iter() if e.tag.endswith("polyline")]) == 2  # the NaN breaks the line
    b = ET.fromstring(svg.bar_chart(["s1", "s2"], {"m": [1.0, math.nan]}, "t", "y"))
    assert len([e for e in b.iter() if e.tag.endswith("rect")]) == 1 + 1 + 1  # background, legend, one bar
    h = ET.fromstring(svg.hbar_chart(["m<1>"], [2.5], "t", "s"))
    assert any(e.text == "m<1>" for e in h.iter())  # escaped, still valid XML


def test_markdown_hand_case():
    text = markdown([{"dataset": "d", "method": "m", "scenes": 2, "x": 1.234, "y": math.nan}])
    assert text.splitlines()[2] == "| d | m | 2 | 1.23 | — |"


def test_html_references_only_local_files(bench_out):
    result, out, index = bench_out
    html = index.read_text()
    assert "http://" not in html and "https://" not in html
    import re
    for src in re.findall(r'src="([^"]+)"', html):
        assert (out / src).is_file(), src
    for r in result.records:
        assert f'data-scene="{r["key"]}"' in html


def test_report_appears_whole_or_leaves_the_earlier_one(bench_out, tmp_path, monkeypatch):
    """issue 23: a failure while writing the report (here the HTML page, written after the tables and plots are
    built) leaves no new file, and an earlier report as it was."""
    import stereodepth.bench.report as report

    result, _, _ = bench_out

    def broken(*args, **kwargs):
        raise RuntimeError("no space left")

    fresh = tmp_path / "fresh"
    fresh.mkdir()
    monkeypatch.setattr(report, "html_report", broken)
    with pytest.raises(RuntimeError):
        write_report(result, fresh)
    assert not list(fresh.iterdir())
    monkeypatch.undo()
    earlier = tmp_path / "earlier"
    write_report(result, earlier, command="first")
    before = {p: p.read_bytes() for p in earlier.rglob("*") if p.is_file()}
    monkeypatch.setattr(report, "html_report", broken)
    monkeypatch.setattr(report, "markdown_report", lambda *a: "# second\n")
    with pytest.raises(RuntimeError):
        write_report(result, earlier, command="second")
    assert {p: p.read_bytes() for p in earlier.rglob("*") if p.is_file()} == before
