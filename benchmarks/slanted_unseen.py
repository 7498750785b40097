"""`slanted` on Middlebury scenes its settings were never chosen on: Middlebury 2003 (Cones, Teddy) and 2001
(Tsukuba, Venus, Sawtooth, Bull, Poster, Barn1, Barn2), beside `slanted` without the fallback, `accurate` (the
fallback alone) and `default`. Bad-1 and bad-2 over every pixel with ground truth, dense outputs, one process.

    python benchmarks/slanted_unseen.py [--data ../shared/data]
    python benchmarks/slanted_unseen.py --params "levels=3" --only-slanted   # `slanted` beside it with these changed
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from middlebury_vs_opencv import DEFAULT_DATA  # noqa: E402

from stereodepth import match  # noqa: E402
from stereodepth.datasets import middlebury2001, middlebury2003  # noqa: E402
from stereodepth.datasets.sample import Sample  # noqa: E402
from stereodepth.pipeline import PRESETS  # noqa: E402
from slanted import slanted_runner  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path(os.environ.get("STEREODEPTH_DATA", DEFAULT_DATA)))
    ap.add_argument("--params", default="", help="add a column: the slanted preset with these optimizer "
                    "parameters replaced, e.g. 'levels=3'")
    ap.add_argument("--only-slanted", action="store_true", help="leave out the peers (no fallback, accurate, default)")
    args = ap.parse_args()
    roots = [(args.data / "middlebury2003", middlebury2003), (args.data / "middlebury2001", middlebury2001)]
    if not all(r.is_dir() for r, _ in roots):
        sys.exit(f"Middlebury 2001/2003 data not found under {args.data}; pass --data pointing to shared/data")
    preset = dict(PRESETS["slanted"]["optimizer"])
    preset.pop("method")
    without = {k: v for k, v in preset.items() if k not in ("fallback_preset", "median_radius")}
    methods = {
        "slanted": slanted_runner(preset),
        "slanted, no fallback": slanted_runner(without),
        "accurate": lambda s: match(s.left, s.right, s.max_disparity, 0, preset="accurate", dense=True),
        "default": lambda s: match(s.left, s.right, s.max_disparity, 0, preset="default", dense=True),
    }
    if args.only_slanted:
        methods = {"slanted": methods["slanted"]}
    if args.params:
        methods[f"slanted, {args.params}"] = slanted_runner({**preset, **eval(f"dict({args.params})")})
    warm = np.random.default_rng(0).integers(0, 255, (48, 96), dtype=np.uint8)
    for run in methods.values():  # compile the JIT kernels outside the timed calls
        run(Sample("warm-up", np.roll(warm, 4, axis=1), warm, None, {}, None, 16))
    scores = {m: [] for m in methods}
    print("| scene | " + " | ".join(f"{m} bad-1 / bad-2 / s" for m in methods) + " |")
    print("|---|" + "--:|" * len(methods))
    for root, module in roots:
        for s in module.iter_scenes(root):
            cells = []
            for m, run in methods.items():
                t0 = time.perf_counter()
                d = run(s)
                t = time.perf_counter() - t0
                valid = np.isfinite(s.gt)
                err = np.abs(np.clip(d, 0, s.max_disparity) - s.gt)[valid]
                scores[m].append((100 * np.mean(~(err <= 1)), 100 * np.mean(~(err <= 2)), t))
                cells.append(f"{scores[m][-1][0]:.2f} / {scores[m][-1][1]:.2f} / {t:.1f}")
            print(f"| {s.name} | " + " | ".join(cells) + " |", flush=True)
    print("| **mean** | " + " | ".join(
        "{:.2f} / {:.2f} / {:.1f}".format(*np.mean(scores[m], axis=0)) for m in methods) + " |")
    print(f"{os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
