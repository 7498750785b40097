"""Source views before and after a change to mvs/view_selection.py, and what they do to the depth maps.

--part sources (cheap, no dense matching): the 4 sources of every view, chosen by this checkout's code and by
the code under --base (a child process with that PYTHONPATH), for
* fountain-exact: Strecha fountain-P11's exact cameras with the sparse points `stereodepth mvs` builds
  (mvs.sparse.with_sparse_points at full size; --exact-points reads them from an mvs run's OUT/.work/sparse.npz),
* fountain-photos: a `stereodepth reconstruct` output (--photos DIR: its COLMAP model and COLMAP's points),
* temple, dino (Middlebury SparseRings) with the sparse points `stereodepth mvs` builds, and with the depth range
  benchmarks/mvs.py gives them (no points),
* the synthetic scenes of tests/mvs_scenes.py (planes, 4 and 6 views),
all at --scale (default 0.25).

--part dense: PatchMatch's first (photometric) pass, every pixel kept (`patchmatch_view(unfiltered=True)`, the
maps `mvs` keeps in OUT/.work/first), of the fountain views whose sources changed, with the old and the new
sources (--unchanged: the others instead, once), both computed by this checkout's PatchMatch, scored as
benchmarks/reconstruct.py scores depth maps: the share of the exact-camera feature points (--points cache) within
1 % relative depth error. The depth ranges are the runs' own (OUT/.work/key.json); the score of the run's saved
first pass (an older PatchMatch, for the old sources) is printed beside.

--part rings: temple and dino as `stereodepth mvs` runs them (its sparse points, both PatchMatch passes, fusion),
before (--base) and after, scored as benchmarks/mvs.py scores them.

Usage: PYTHONPATH=src python benchmarks/view_selection.py --part sources --base /work/base2/src \
           --exact-points EXACT_RUN/.work/sparse.npz --photos RECON_OUT --save sources.json
       PYTHONPATH=src python benchmarks/view_selection.py --part dense --base /work/base2/src \
           --exact-run EXACT_RUN --photos RECON_OUT --points points.npz --sources sources.json
       PYTHONPATH=src python benchmarks/view_selection.py --part rings --scale 0.5 --base /work/base2/src
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
DATA = HERE.parents[0] / ".." / "shared" / "data"
FOUNTAIN = DATA / "mvs" / "strecha_fountain_P11"
RINGS = {"temple": DATA / "middlebury_mview" / "templeSparseRing",
         "dino": DATA / "middlebury_mview" / "dinoSparseRing"}


def scenes(args) -> dict:
    """name -> Scene (scaled), the scenes whose sources are compared."""
    from stereodepth.mvs import read_scene
    from stereodepth.mvs.sparse import with_sparse_points

    sys.path.insert(0, str(HERE.parent / "tests"))
    from mvs_scenes import as_scene, planes_scene

    out = {}
    exact = read_scene(FOUNTAIN)
    pts = np.load(args.exact_points)["points"] if args.exact_points else with_sparse_points(exact).points
    out["fountain-exact"] = replace(exact, points=pts).scaled(args.scale)
    if args.photos:
        out["fountain-photos"] = read_scene(args.photos).scaled(args.scale)
    for name, root in RINGS.items():
        full = read_scene(root)
        out[f"{name}-points"] = with_sparse_points(full).scaled(args.scale)
        out[f"{name}-range"] = ring_range(full, args.scale)
    for n in (4, 6):
        out[f"planes-{n}"] = as_scene(planes_scene(n_views=n, size=(64, 48)))
        out[f"planes-{n}-points"] = with_sparse_points(as_scene(planes_scene(n_views=n, size=(256, 192)),
                                                                depth_range=False))
    return out


def ring_range(full, scale):
    """The scene as benchmarks/mvs.py runs it: no points, the 0.5-99.5 % depth range of its feature points."""
    from stereodepth.mvs.sparse import triangulate_features

    obs = triangulate_features(full)
    scene = full.scaled(scale)
    z = np.concatenate([scene.views[i].project(obs.points[obs.view == i])[1] for i in range(len(scene))])
    near, far = np.percentile(z, [0.5, 99.5])
    return scene.with_depth_range(near * 0.9, far * 1.1)


def sources_json(args):
    from stereodepth.mvs.view_selection import select_source_views

    print(json.dumps({name: [select_source_views(s, i, 4) for i in range(len(s))]
                      for name, s in scenes(args).items()}))


def run_child(args, pythonpath) -> dict:
    cmd = [sys.executable, __file__, "--part", "sources-json", "--scale", str(args.scale)]
    cmd += ["--exact-points", args.exact_points] if args.exact_points else []
    cmd += ["--photos", args.photos] if args.photos else []
    env = dict(os.environ, PYTHONPATH=pythonpath)
    return json.loads(subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout)


def compare_sources(args):
    before = run_child(args, args.base)
    after = run_child(args, str(HERE.parent / "src"))
    print("| scene | view | before | after | |\n|---|--:|---|---|---|")
    for name in after:
        for i, (b, a) in enumerate(zip(before[name], after[name])):
            same = "" if a == b else ("same set" if set(a) == set(b) else "**changed**")
            print(f"| {name} | {i} | {', '.join(map(str, b))} | {', '.join(map(str, a))} | {same} |")
    if args.save:
        Path(args.save).write_text(json.dumps({"before": before, "after": after}))


def dense(args):
    sys.path.insert(0, str(HERE))
    from reconstruct import depth_agreement, feature_points

    from stereodepth.io.pfm import write_pfm
    from stereodepth.mvs import read_scene
    from stereodepth.mvs.patchmatch import PatchMatchParams, patchmatch_view
    from stereodepth.mvs.sparse import Observations
    from stereodepth.sfm import umeyama

    chosen = json.loads(Path(args.sources).read_text())
    exact_full = read_scene(FOUNTAIN)
    names = [v.name for v in exact_full.views]
    obs = feature_points(exact_full, Path(args.points))
    model = read_scene(args.photos)
    by = {v.name: v for v in model.views}
    sim = umeyama(np.array([by[n].center for n in names]), np.array([v.center for v in exact_full.views]))
    runs = {"fountain-photos": (model.scaled(args.scale), Path(args.photos), sim),
            "fountain-exact": (exact_full.scaled(args.scale), Path(args.exact_run), (1.0, np.eye(3), np.zeros(3)))}
    print("| cameras | view | sources | within 1 % | the run's saved map | median rel. | points | s |\n"
          "|---|--:|---|--:|--:|--:|--:|--:|")
    for name, (scene, run, similarity) in runs.items():
        key = json.loads((run / ".work" / "key.json").read_text())
        ranges = {i: tuple(v["range"]) for i, v in enumerate(key["scene"])}
        stems = {i: v.stem for i, v in enumerate(scene.views)}

        def score(depth, i, scene=scene, similarity=similarity):
            m = obs.view == i
            o = Observations(obs.points[m], np.zeros(m.sum(), int), obs.pixel[m])
            with tempfile.TemporaryDirectory() as tmp:
                (Path(tmp) / "depth").mkdir()
                write_pfm(Path(tmp) / "depth" / f"{stems[i]}.pfm", depth)
                return depth_agreement(scene, Path(tmp), o, [names[i]], similarity)
        for i in range(len(scene)):
            old, new = chosen["before"][name][i], chosen["after"][name][i]
            if args.views and i not in args.views or (set(old) == set(new)) != args.unchanged:
                continue
            for label, srcs in (("before", old), ("after", new)) if set(old) != set(new) else (("both", new),):
                t = time.perf_counter()
                depth = patchmatch_view(scene, i, srcs, PatchMatchParams(), ranges[i], unfiltered=True).depth
                seconds = time.perf_counter() - t
                saved = run / ".work" / "first" / f"{stems[i]}.npz"
                scores = [score(depth, i)]
                if label != "after" and saved.is_file():
                    scores.append(score(np.load(saved)["depth"], i))
                cells = " | ".join(f"{100 * share:.2f} %" for _, share, _ in scores)
                print(f"| {name} | {i} | {label}: {', '.join(map(str, srcs))} | {cells}{' | -' * (2 - len(scores))} | "
                      f"{scores[0][0]:.4f} | {scores[0][2]} | {seconds:.0f} |", flush=True)


def rings(args):
    """The temple and dino rings as `stereodepth mvs` runs them (its sparse points, no depth range), PatchMatch
    with both passes and fusion, scored as benchmarks/mvs.py scores them; before (--base) and after, each in a
    child process."""
    for name in args.ring_scenes.split(","):
        for label, path in (("before", args.base), ("after", str(HERE.parent / "src"))):
            cmd = [sys.executable, __file__, "--part", "ring-child", "--ring-scenes", name, "--scale", str(args.scale)]
            env = dict(os.environ, PYTHONPATH=path)
            out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout.strip()
            print(f"| {name} | {label} | {out} |", flush=True)


def ring_child(args):
    sys.path.insert(0, str(HERE))
    from mvs import feature_agreement, silhouette_scores, silhouettes

    from stereodepth.mvs import read_scene
    from stereodepth.mvs.fusion import fuse
    from stereodepth.mvs.patchmatch import PatchMatchParams, patchmatch_scene
    from stereodepth.mvs.sparse import triangulate_features, with_sparse_points

    full = read_scene(RINGS[args.ring_scenes])
    obs = triangulate_features(full)
    scene = with_sparse_points(full).scaled(args.scale)
    t, c = time.perf_counter(), time.process_time()
    res = patchmatch_scene(scene, PatchMatchParams())
    depths = {i: r.depth for i, r in res.items()}
    cloud = fuse(scene, depths, {i: r.normal for i, r in res.items()}, min_views=3)
    seconds, cpu = time.perf_counter() - t, time.process_time() - c
    med, share, n = feature_agreement(scene, obs, depths, args.scale)
    inside, covered = silhouette_scores(scene, cloud, silhouettes(scene))
    print(f"{n} | {med:.4f} | {100 * share:.2f} % | {100 * inside:.2f} % | {100 * covered:.2f} % | {len(cloud)} | "
          f"{seconds:.0f} | {cpu:.0f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--part", choices=["sources", "sources-json", "dense", "rings", "ring-child"], default="sources")
    ap.add_argument("--scale", type=float, default=0.25)
    ap.add_argument("--base", default="/work/base2/src", help="PYTHONPATH of the code before the change")
    ap.add_argument("--exact-points", default=None, help="OUT/.work/sparse.npz of an mvs run on fountain-P11")
    ap.add_argument("--photos", default=None, help="a reconstruct output folder on fountain-P11")
    ap.add_argument("--exact-run", default=None, help="an mvs output folder on fountain-P11 (exact cameras)")
    ap.add_argument("--points", default=None, help="scoring points cache (benchmarks/reconstruct.py --points)")
    ap.add_argument("--save", default=None, help="--part sources: write the sources to this JSON")
    ap.add_argument("--sources", default=None, help="--part dense: the JSON of --part sources --save")
    ap.add_argument("--views", type=lambda s: [int(v) for v in s.split(",")], default=None)
    ap.add_argument("--unchanged", action="store_true", help="--part dense: score the views whose sources are "
                    "the same set instead (once)")
    ap.add_argument("--ring-scenes", default="temple,dino")
    args = ap.parse_args()
    ap_parts = {"sources": compare_sources, "sources-json": sources_json, "dense": dense, "rings": rings,
                "ring-child": ring_child}
    ap_parts[args.part](args)


if __name__ == "__main__":
    main()
