"""Issue 25's speed table in one command: each heavy method beside today's main (or its peer) in the same run.

It runs the four per-method scripts one after the other, each of which alternates the baseline and this tree in
fresh processes and prints its own table with the accuracy columns beside the times:

- ``mvs``: multi-view PatchMatch on fountain-P11 (``benchmarks/speed_mvs.py``);
- ``slanted``: two-view slanted PatchMatch on the MiddEval3-Q training scenes (``benchmarks/speed_slanted.py``);
- ``psmnet``: PSMNet in float32 on KITTI 000070 against the public code's computation
  (``benchmarks/speed_psmnet.py``);
- ``video``: stereo video at 640x480 against OpenCV SGBM (``benchmarks/speed_video.py``).

The baseline is a checkout of the commit to compare with, given by ``--base`` (its ``src`` folder). The limit
analysis of each method is in RESULTS.md next to its figures.

    python benchmarks/speed.py [--parts mvs,slanted,psmnet,video] [--data ../shared/data] [--base OTHER/src]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
PARTS = {"mvs": "speed_mvs.py", "slanted": "speed_slanted.py", "psmnet": "speed_psmnet.py",
         "video": "speed_video.py"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default=",".join(PARTS), help="comma-separated subset of " + ", ".join(PARTS))
    ap.add_argument("--data", type=Path, default=HERE.parent.parent / "shared" / "data")
    ap.add_argument("--base", default=None, help="src folder of the baseline tree (each script's default if unset)")
    args = ap.parse_args()
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    unknown = [p for p in parts if p not in PARTS]
    if unknown:
        ap.error(f"unknown part(s) {', '.join(unknown)}; choose from {', '.join(PARTS)}")
    status = 0
    for part in parts:
        print(f"\n## {part} ({PARTS[part]})", flush=True)
        cmd = [sys.executable, str(HERE / PARTS[part]), "--data", str(args.data)]
        if args.base:
            cmd += ["--base", args.base]
        status |= subprocess.call(cmd)
    return status


if __name__ == "__main__":
    sys.exit(main())
