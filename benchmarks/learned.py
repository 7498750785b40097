"""Learned stereo against the classical pipeline and OpenCV, in one process: accuracy and CPU seconds per pair.

MC-CNN part (functions ``mccnn_*``): MC-CNN-fast and -accurate with the real mccnn 1.4.1 Middlebury weights, as
preset ``mccnn`` / ``mccnn_fast`` (the paper's post-processing with our stages) and as the cost of our ``default``
preset (its SGM and refinement), against ``default`` and OpenCV SGBM (bench.methods.opencv_sgbm), on

- MiddEval3 quarter-size training scenes, CLEAN (held out of mccnn's training: Adirondack) and CONTAMINATED (every
  other scene may be in mccnn's training set: ArtL, Jadeplant, Motorcycle, ... Teddy);
- Middlebury 2003 Cones and 2001 Barn1 (clean), and KITTI 2012 000070 (D1-all, KITTI is not in mccnn's training).

Network part (``--part networks``, functions ``network_*``): PSMNet with its KITTI 2015 checkpoint on KITTI 2012
000070 (D1-all and D1-noc) as the public code computes it (reference timing) and as ours does (float32; ``auto`` =
bfloat16 3-D stage on AMX CPUs), then on the MiddEval3-Q training scenes (a domain PSMNet never saw).

Scores: Middlebury bad-2 over all pixels with GT (SDK semantics, bench.scoring), KITTI D1-all; dense outputs.
Time: CPU seconds (process_time, all threads) per pair, one call each, after a warm-up on a small crop. The
accurate net's cost volume is the expensive part (FC layers on every (pixel, disparity)): ``--volumes DIR`` keeps
each scene's MC-CNN volumes as .npy so that every pipeline on top of them reuses one computation (the CPU time of
the volume is measured once and added to each pipeline's own time).

    python benchmarks/learned.py [--data ../shared/data] [--volumes /tmp/mccnn_volumes] [--nets fast,accurate]
        [--scenes clean|all] [--markdown out.md] [--part mccnn|networks|training|all]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from stereodepth import registry
from stereodepth.bench.methods import opencv_sgbm
from stereodepth.bench.scoring import is_kitti, score
from stereodepth.cost.volume import CostVolume
from stereodepth.datasets import kitti, middlebury2001, middlebury2003, middlebury2014
from stereodepth.pipeline import Pipeline
from stereodepth.refine import fill_background

DEFAULT_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"

#: Scenes mccnn 1.4.1's preprocessing keeps out of its Middlebury training set (2014 Adirondack and Backpack,
#: 2006 Aloe and Baby1, 2005 Art, 2003 Cones, 2001 Barn1); of those, the shared data holds these three.
MCCNN_CLEAN = ("middlebury2014/Adirondack", "middlebury2003/cones", "middlebury2001/barn1")


def mccnn_scenes(data: Path, which: str):
    """(key, sample, clean) for the MC-CNN benchmark: the clean scenes, KITTI 000070, and (``all``) the other
    MiddEval3-Q scenes (contaminated)."""
    q = data / "middlebury2014_trainingQ"
    out = [("middlebury2003/cones", middlebury2003.load_scene(data / "middlebury2003" / "cones"), True),
           ("middlebury2001/barn1", middlebury2001.load_scene(data / "middlebury2001" / "barn1"), True),
           ("middlebury2014/Adirondack", middlebury2014.load_scene(q / "Adirondack"), True),
           ("kitti2012/000070", kitti.load_frame(data / "kitti2012" / "000070", "000070"), True)]
    if which == "all":
        for folder in middlebury2014.find_scenes(q):
            if folder.name != "Adirondack":
                out.append((f"middlebury2014/{folder.name}", middlebury2014.load_scene(folder), False))
    return out


def mccnn_volume(net: str, key: str, sample, cache: Path | None, precision: str = "float32",
                 weights: str | None = None) -> tuple[CostVolume, float]:
    """The MC-CNN volume of ``sample`` with the registered Middlebury weights (or the checkpoint ``weights``), and
    its CPU seconds (cached).

    ``precision`` applies to the accurate net's FC layers (``"bfloat16"``: see mccnn_accurate)."""
    from stereodepth.learned.mccnn.cost import mccnn_accurate, mccnn_fast

    fn = {"fast": mccnn_fast, "accurate": mccnn_accurate}[net]
    stem = f"{key.replace('/', '_')}_{net}" + (f"_{Path(weights).stem}" if weights else "")
    if cache is not None and (cache / f"{stem}.npy").is_file():
        meta = json.loads((cache / f"{stem}.json").read_text())
        return CostVolume(np.load(cache / f"{stem}.npy"), meta["d_min"], meta["invalid_cost"]), meta["cpu_s"]
    from stereodepth.images import to_gray

    left, right = to_gray(sample.left), to_gray(sample.right)  # the presets' colour = gray
    t0 = time.process_time()
    kwargs = {"precision": precision} if net == "accurate" else {}
    if weights:
        kwargs["weights"] = weights
    vol = fn(left, right, sample.max_disparity, sample.min_disparity, **kwargs)
    cpu = time.process_time() - t0
    if cache is not None:
        cache.mkdir(parents=True, exist_ok=True)
        np.save(cache / f"{stem}.npy", vol.data)
        (cache / f"{stem}.json").write_text(json.dumps({"d_min": vol.d_min, "invalid_cost": vol.invalid_cost,
                                                         "cpu_s": cpu, "precision": precision}))
    return vol, cpu


def _precomputed_cost(volume: CostVolume):
    def cost(left, right, max_disparity, min_disparity=0):
        return CostVolume(volume.data.copy(), volume.d_min, volume.invalid_cost)

    return cost


def mccnn_pipelines(net: str) -> dict[str, dict]:
    """Pipelines on top of an MC-CNN volume: the paper-style preset and our default's SGM + refinement."""
    cost = f"mccnn_{net}"
    preset = Pipeline.preset("mccnn" if net == "accurate" else "mccnn_fast").to_dict()
    default = Pipeline.preset("default").to_dict()
    default["cost"] = {"method": cost, "out_of_view": 0.75}
    default["optimizer"].update(registry.costs[cost].optimizer_defaults.get("sgm", {}))
    return {f"mccnn-{net} (preset)": preset, f"mccnn-{net} + default SGM/refinement": default}


def run_on_volume(config: dict, volume: CostVolume, sample) -> np.ndarray:
    """Run ``config`` with its cost replaced by the precomputed ``volume`` (dense output)."""
    name = "_bench_precomputed"
    registry.costs.register(registry.Method(name, _precomputed_cost(volume), 4.0, params=(),
                                            extra_params=("out_of_view",)), replace=True)
    cfg = json.loads(json.dumps(config))
    cfg["cost"] = {"method": name, **({"out_of_view": config["cost"]["out_of_view"]}
                                      if "out_of_view" in config["cost"] else {})}
    return Pipeline.from_dict(cfg).run(sample.left, sample.right, sample.max_disparity, sample.min_disparity,
                                       dense=True, memory_budget=8 * 1024**3)  # KITTI x 192 with cross-based


def headline(sample, disp: np.ndarray) -> float:
    """bad-2 over all GT pixels (%, totbad2: an invalid pixel counts as bad) for Middlebury, D1-all (%) for KITTI."""
    s = score(sample, disp)
    if is_kitti(sample):
        return float(s["regions"]["all"]["d1_all_all"])
    return float(s["regions"]["all"]["totbad2"])


def _cached(net: str, key: str, cache: Path | None) -> bool:
    return cache is not None and (cache / f"{key.replace('/', '_')}_{net}.npy").is_file()


def mccnn_rows(data: Path, nets: list[str], which: str, cache: Path | None,
               cached_only: tuple[str, ...] = (), only: tuple[str, ...] = (),
               weights: dict[str, str] | None = None) -> list[dict]:
    """One row per (scene, method): score and CPU seconds. Nets in ``cached_only`` are skipped on the scenes
    whose volume is not in ``cache`` yet (e.g. while a --precompute-only run is still computing it). ``weights``
    maps a net to a checkpoint used instead of mccnn's (its rows are labelled with the file's name)."""
    weights = weights or {}
    rows = []
    for key, sample, clean in mccnn_scenes(data, which):
        if only and key not in only:
            continue
        base = {"scene": key, "clean": clean, "kitti": is_kitti(sample)}
        t0 = time.process_time()
        disp = Pipeline.preset("default").run(sample.left, sample.right, sample.max_disparity,
                                              sample.min_disparity, dense=True)
        rows.append({**base, "method": "default", "score": headline(sample, disp),
                     "cpu_s": time.process_time() - t0})
        t0 = time.process_time()
        disp = fill_background(opencv_sgbm(sample.left, sample.right, sample.min_disparity, sample.max_disparity))
        rows.append({**base, "method": "opencv-sgbm", "score": headline(sample, disp),
                     "cpu_s": time.process_time() - t0})
        for net in nets:
            if net == "accurate" and not clean:
                continue  # the accurate net's CPU time is spent on the scenes that can be scored honestly
            if net in cached_only and not _cached(net, key, cache):
                continue
            volume, vol_cpu = mccnn_volume(net, key, sample, cache, weights=weights.get(net))
            for name, config in mccnn_pipelines(net).items():
                if net in weights:
                    name = name.replace(f"mccnn-{net}", f"mccnn-{net} [{Path(weights[net]).name}]")
                t0 = time.process_time()
                disp = run_on_volume(config, volume, sample)
                rows.append({**base, "method": name, "score": headline(sample, disp),
                             "cpu_s": vol_cpu + time.process_time() - t0})
        print(json.dumps([r for r in rows if r["scene"] == key]), flush=True)
    return rows


def mccnn_trained_rows(data: Path, weights: str, held_out: list[str]) -> list[dict]:
    """A fast net trained here (``stereodepth train mccnn ... --hold-out``) on its held-out MiddEval3-Q scenes:
    census + SGM (``default``) against the trained net's cost with the same SGM and refinement and with preset
    ``mccnn_fast`` (and, for reference, the mccnn package's fast weights: clean on Adirondack, CONTAMINATED on
    every other scene)."""
    from stereodepth.images import to_gray
    from stereodepth.learned.mccnn.cost import mccnn_fast

    rows = []
    q = data / "middlebury2014_trainingQ"
    pipelines = mccnn_pipelines("fast")
    for name in held_out:
        sample = middlebury2014.load_scene(q / name)
        t0 = time.process_time()
        disp = Pipeline.preset("default").run(sample.left, sample.right, sample.max_disparity, 0, dense=True)
        rows.append({"scene": name, "method": "default (census + SGM)", "score": headline(sample, disp),
                     "cpu_s": time.process_time() - t0})
        for label, w in (("trained here", weights), ("mccnn 1.4.1 fast weights", "mccnn-fast-middlebury")):
            t0 = time.process_time()
            vol = mccnn_fast(to_gray(sample.left), to_gray(sample.right), sample.max_disparity, 0, weights=w)
            vol_cpu = time.process_time() - t0
            for how, key in ((" + default SGM/refinement", "mccnn-fast + default SGM/refinement"),
                             (" (preset mccnn_fast)", "mccnn-fast (preset)")):
                t0 = time.process_time()
                disp = run_on_volume(pipelines[key], vol, sample)
                rows.append({"scene": name, "method": label + how, "score": headline(sample, disp),
                             "cpu_s": vol_cpu + time.process_time() - t0})
        print(json.dumps([r for r in rows if r["scene"] == name]), flush=True)
    return rows


def mccnn_trained_table(rows: list[dict]) -> str:
    methods = list(dict.fromkeys(r["method"] for r in rows))
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    get = {(r["scene"], r["method"]): r for r in rows}
    lines = ["| held-out scene (bad-2 all %) | " + " | ".join(methods) + " |", "|---|" + "---:|" * len(methods)]
    for sc in scenes:
        lines.append(f"| {sc} | " + " | ".join(f"{get[sc, m]['score']:.2f}" for m in methods) + " |")
    lines.append("| mean | " + " | ".join(f"{np.mean([r['score'] for r in rows if r['method'] == m]):.2f}"
                                          for m in methods) + " |")
    return "\n".join(lines)


def mccnn_table(rows: list[dict]) -> str:
    methods = list(dict.fromkeys(r["method"] for r in rows))
    scenes = list(dict.fromkeys(r["scene"] for r in rows))
    get = {(r["scene"], r["method"]): r for r in rows}
    lines = ["| scene | training | " + " | ".join(methods) + " |", "|---|---|" + "---:|" * len(methods)]
    for s in scenes:
        first = next(r for r in rows if r["scene"] == s)
        tag = "clean" if first["clean"] else "CONTAMINATED"
        cells = [f"{get[s, m]['score']:.2f} / {get[s, m]['cpu_s']:.1f}" if (s, m) in get else "—" for m in methods]
        lines.append(f"| {s} ({'D1-all' if first['kitti'] else 'bad-2 all'}) | {tag} | " + " | ".join(cells) + " |")
    for label, pick in (("mean, clean Middlebury", lambda r: r["clean"] and not r["kitti"]),
                        ("mean, CONTAMINATED MiddEval3-Q", lambda r: not r["clean"])):
        cells = []
        for m in methods:
            vals = [r["score"] for r in rows if r["method"] == m and pick(r)]
            n_all = len({r["scene"] for r in rows if pick(r)})
            cells.append(f"{np.mean(vals):.2f}" + ("" if len(vals) == n_all else f" ({len(vals)} scenes)")
                         if vals else "—")
        if any(c != "—" for c in cells):
            lines.append(f"| {label} | | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def network_rows(data: Path, scenes: str, threads: int = 2) -> list[dict]:
    """PSMNet (KITTI 2015 checkpoint) rows: on KITTI 2012 000070 the public code's computation (loop-built volume,
    unfolded batch norms, whole-volume regression: the reference timing) beside ours in float32 and in the
    default ``auto`` precision (bfloat16 3-D stage where the CPU has AMX), all in this process; then ours on the
    MiddEval3-Q scenes (``all``) or Adirondack only (``clean``). CPU seconds (process_time, ``threads`` torch
    threads) and wall seconds per pair."""
    import torch

    from stereodepth.learned.network_method import load_network, match_network

    torch.set_num_threads(threads)
    reference = load_network("psmnet", "psmnet-kitti2015", prepare=False)
    reference.volume, reference.band = "loop", None
    variants = {"psmnet reference (loop volume)": reference,
                "psmnet float32": load_network("psmnet", "psmnet-kitti2015", precision="float32"),
                "psmnet": load_network("psmnet", "psmnet-kitti2015", precision="auto")}
    rows = []

    def run(key, sample, name, model):
        t0, w0 = time.process_time(), time.perf_counter()
        disp = match_network(sample.left, sample.right, "psmnet", sample.max_disparity, sample.min_disparity,
                             model=model)
        cpu, wall = time.process_time() - t0, time.perf_counter() - w0
        row = {"scene": key, "method": name, "kitti": is_kitti(sample), "cpu_s": cpu, "wall_s": wall}
        if is_kitti(sample):
            regions = score(sample, disp)["regions"]
            row["score"] = float(regions["all"]["d1_all_all"])
            row["d1_noc"] = float(regions["nonocc"]["d1_all_all"])
        else:
            row["score"] = float(score(sample, disp)["regions"]["all"]["totbad2"])
        rows.append(row)
        print(json.dumps(row), flush=True)

    k = kitti.load_frame(data / "kitti2012" / "000070", "000070", color=True)
    for name, model in variants.items():
        run("kitti2012/000070", k, name, model)
    q = data / "middlebury2014_trainingQ"
    for folder in middlebury2014.find_scenes(q):
        if scenes == "all" or folder.name == "Adirondack":
            run(f"middlebury2014/{folder.name}", middlebury2014.load_scene(folder), "psmnet", variants["psmnet"])
    return rows


def network_table(rows: list[dict]) -> str:
    """KITTI rows (D1-all, D1-noc, seconds) and the MiddEval3-Q mean; every row says what the weights saw."""
    lines = ["PSMNet weights: Scene Flow, then fine-tuned on KITTI 2015 training (KITTI 2012 000070 is not one of "
             "those frames but the same sensor and domain); Middlebury is outside its training.", "",
             "| scene | method | weights saw | D1-all % | D1-noc % | CPU s | wall s |",
             "|---|---|---|---:|---:|---:|---:|"]
    for r in rows:
        if r["kitti"]:
            lines.append(f"| {r['scene']} | {r['method']} | KITTI 2015 train | {r['score']:.3f} | {r['d1_noc']:.3f} "
                         f"| {r['cpu_s']:.1f} | {r['wall_s']:.1f} |")
    mid = [r for r in rows if not r["kitti"]]
    if mid:
        lines += ["", "| MiddEval3-Q | method | weights saw | mean bad-2 all % | scenes | CPU s / pair "
                  "| wall s / pair |",
                  "|---|---|---|---:|---:|---:|---:|",
                  f"| training scenes | psmnet | KITTI 2015 train (not Middlebury) | "
                  f"{np.mean([r['score'] for r in mid]):.2f} | {len(mid)} | {np.mean([r['cpu_s'] for r in mid]):.1f} "
                  f"| {np.mean([r['wall_s'] for r in mid]):.1f} |"]
    return "\n".join(lines)


def training_rows(gcnet_steps: int = 300, raft_steps: int = 100) -> list[dict]:
    """The longer random-dot training runs: GC-Net (F = 8, D = 32, L1) and a narrow RAFT-Stereo (hidden 32, one
    GRU level, 2 correlation levels of radius 3, 4 iterations, sequence loss gamma 0.9), 64 x 32 pairs, one torch
    thread; loss and held-out EPE (8 pairs of another seed) before and after."""
    import torch

    from stereodepth.learned.gcnet import GCNet
    from stereodepth.learned.raft_stereo import RAFTStereo, RAFTStereoConfig
    from stereodepth.learned.train_networks import train_on_random_dots

    torch.set_num_threads(1)
    small = RAFTStereoConfig(hidden_dims=(32, 32, 32), n_gru_layers=1, corr_levels=2, corr_radius=3)
    runs = {"gcnet (L1)": (GCNet(32, features=8), "l1", gcnet_steps, 4, 1e-3, "imagenet"),
            "raft-stereo (sequence)": (RAFTStereo(small, iters=4), "sequence", raft_steps, 2, 1e-3, "signed")}
    rows = []
    for name, (model, loss, steps, batch, lr, norm) in runs.items():
        run = train_on_random_dots(model, loss, steps, batch=batch, height=32, width=64, max_disparity=12, lr=lr,
                                   normalise=norm, seed=0)
        row = {"model": name, "steps": steps, "batch": batch, "loss_first5": float(np.mean(run.losses[:5])),
               "loss_last10": float(np.mean(run.losses[-10:])), "epe_before": run.epe_before,
               "epe_after": run.epe_after, "seconds": run.seconds}
        rows.append(row)
        print(json.dumps(row), flush=True)
    return rows


def training_table(rows: list[dict]) -> str:
    lines = ["| model | steps x batch | loss (first 5 -> last 10) | held-out EPE px (before -> after) | s |",
             "|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['model']} | {r['steps']} x {r['batch']} | {r['loss_first5']:.2f} -> "
                     f"{r['loss_last10']:.2f} | {r['epe_before']:.2f} -> {r['epe_after']:.2f} | {r['seconds']:.0f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--volumes", type=Path, default=None, help="folder caching the MC-CNN volumes (.npy)")
    ap.add_argument("--nets", default="fast,accurate")
    ap.add_argument("--scenes", choices=("clean", "all"), default="all")
    ap.add_argument("--markdown", type=Path, default=None)
    ap.add_argument("--kitti-precision", default="float32", choices=("float32", "bfloat16"),
                    help="FC precision of the accurate net on KITTI (its 1241x376x192 volume is the costliest)")
    ap.add_argument("--precompute-only", action="store_true", help="only compute and cache the MC-CNN volumes")
    ap.add_argument("--only", default="", help="comma-separated scene keys to run (e.g. kitti2012/000070)")
    ap.add_argument("--cached-only", default="", help="nets (e.g. accurate) to run only where their volume is cached")
    ap.add_argument("--trained", default=None, help="weights of a fast net trained here: score it on --held-out")
    ap.add_argument("--held-out", default="Adirondack,Motorcycle,Teddy", help="its held-out MiddEval3-Q scenes")
    ap.add_argument("--accurate-weights", default=None,
                    help="an accurate net's checkpoint (e.g. trained here) instead of mccnn's, for the mccnn rows")
    ap.add_argument("--part", choices=("mccnn", "networks", "training", "all"), default="mccnn",
                    help="mccnn rows, the end-to-end network rows (PSMNet), the GC-Net / RAFT-Stereo random-dot "
                         "training runs, or all")
    args = ap.parse_args()
    if args.part in ("training", "all"):
        table = training_table(training_rows())
        print(table)
        if args.part == "training":
            if args.markdown:
                args.markdown.write_text(table + "\n")
            return
    if args.part in ("networks", "all"):
        table = network_table(network_rows(args.data, args.scenes))
        print(table)
        if args.markdown and args.part == "networks":
            args.markdown.write_text(table + "\n")
        if args.part == "networks":
            return
    nets = [n for n in args.nets.split(",") if n]
    weights = {"accurate": args.accurate_weights} if args.accurate_weights else {}
    if args.precompute_only:
        for key, sample, clean in mccnn_scenes(args.data, args.scenes):
            for net in nets:
                if net == "accurate" and not clean:
                    continue
                precision = args.kitti_precision if key.startswith("kitti") else "float32"
                _, cpu = mccnn_volume(net, key, sample, args.volumes, precision, weights.get(net))
                print(f"{key} {net}: {cpu:.1f} CPU s", flush=True)
        return
    if args.trained:
        table = mccnn_trained_table(mccnn_trained_rows(args.data, args.trained, args.held_out.split(",")))
        print(table)
        if args.markdown:
            args.markdown.write_text(table + "\n")
        return
    rows = mccnn_rows(args.data, nets, args.scenes, args.volumes,
                      tuple(n for n in args.cached_only.split(",") if n),
                      tuple(k for k in args.only.split(",") if k), weights)
    table = ("Cells: score / CPU s per pair (score = bad-2 % over all GT pixels for Middlebury, D1-all % for "
             "KITTI; lower is better).\n\n" + mccnn_table(rows))
    print(table)
    if args.markdown:
        args.markdown.write_text(table + "\n")


if __name__ == "__main__":
    main()
