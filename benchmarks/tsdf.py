"""TSDF fusion of MVS depth maps against Poisson meshes of the fused cloud, on fountain-P11 (the open3d and mesh
extras).

Input: an output folder of ``stereodepth mvs ... --scale S --mesh`` (depth/*.pfm, cameras/, fused.ply, mesh.ply).
Meshes compared:

- ``tsdf``: :func:`stereodepth.interop.tsdf.fuse_tsdf` of the depth maps (their own scaled cameras), at the
  default voxel (1.5 median pixel footprints) and at the voxels given with ``--voxels``;
- ``poisson (colmap)``: the project's mesh, pycolmap's screened Poisson of fused.ply (``mvs --mesh``: depth 10,
  trim 7), re-run here for its time;
- ``poisson (open3d)``: Open3D's own screened Poisson of the same fused.ply (depth 10), untrimmed and with the
  vertices of the lowest 10 % octree density removed (Open3D's recipe): the stereo-free half of Open3D's
  pipeline on the same points, so the comparison isolates the meshing step.

Score: the exact-camera triangulated feature points of the full-size scene (stereodepth.mvs.sparse, as
benchmarks/mvs_mesh.py) and their distance to each mesh's surface (point to triangle, Open3D's
RaycastingScene); plus the share of the features within 2 cm and 5 cm. Each mesher runs in its own subprocess:
the time is its wall clock, the memory its peak RSS counted from the moment its libraries are imported (VmHWM reset
then), beside its RSS at that moment.

Usage: PYTHONPATH=src python benchmarks/tsdf.py --mvs fountain025 [--voxels 0.01,0.02]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
FOUNTAIN = DATA / "mvs" / "strecha_fountain_P11"


def _status_mb(field: str) -> float:
    """A memory figure of /proc/self/status (Linux), in MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) / 1024
    return float("nan")


def _reset_peak() -> None:
    """Start the peak RSS (VmHWM) again from the current RSS, so that the imports' own peak does not count."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass


def worker(method: str, mvs: Path, out: Path, voxel: float | None) -> dict:
    """Run one mesher on the MVS output; write its mesh to ``out``; return its time and memory."""
    import open3d as o3d

    from stereodepth.interop.frames import read_sequence
    from stereodepth.interop.tsdf import default_voxel, fuse_tsdf, write_mesh
    from stereodepth.mvs.mesh import poisson_mesh

    base = _status_mb("VmRSS")
    _reset_peak()
    t0 = time.perf_counter()
    info = {}
    if method == "tsdf":
        seq = read_sequence(mvs)
        voxel = voxel or default_voxel(seq)
        write_mesh(out, fuse_tsdf(seq, voxel=voxel))
        info["voxel"] = voxel
    elif method == "poisson-colmap":
        poisson_mesh(mvs / "fused.ply", out, depth=10, trim=7.0)
    else:
        pcd = o3d.io.read_point_cloud(str(mvs / "fused.ply"))
        mesh, dens = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=10)
        if method == "poisson-open3d-trim":
            dens = np.asarray(dens)
            mesh.remove_vertices_by_mask(dens < np.quantile(dens, 0.1))
        o3d.io.write_triangle_mesh(str(out), mesh)
    info.update(seconds=time.perf_counter() - t0, peak_mb=_status_mb("VmHWM"), base_mb=base)
    return info


def score(mesh_path: Path, features: np.ndarray) -> dict:
    import open3d as o3d

    mesh = o3d.io.read_triangle_mesh(str(mesh_path))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    d = scene.compute_distance(o3d.core.Tensor(features.astype(np.float32))).numpy()
    return dict(vertices=len(mesh.vertices), triangles=len(mesh.triangles), median_mm=np.median(d) * 1000,
                p90_mm=np.percentile(d, 90) * 1000, within2=np.mean(d < 0.02), within5=np.mean(d < 0.05))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mvs", type=Path, required=True, help="output folder of `stereodepth mvs --mesh`")
    ap.add_argument("--voxels", default="", help="extra TSDF voxel sizes (m), comma-separated")
    ap.add_argument("--worker", nargs=3, metavar=("METHOD", "OUT", "VOXEL"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        method, out, vox = args.worker
        print(json.dumps(worker(method, args.mvs, Path(out), float(vox) or None)))
        return
    from stereodepth.mvs import read_scene
    from stereodepth.mvs.sparse import triangulate_features

    if not FOUNTAIN.is_dir():
        sys.exit(f"fountain-P11 not found at {FOUNTAIN}")
    features = np.unique(triangulate_features(read_scene(FOUNTAIN)).points, axis=0)
    print(f"{len(features)} triangulated feature points (exact cameras, full size)\n")
    runs = [("tsdf", 0.0)] + [("tsdf", float(v)) for v in args.voxels.split(",") if v] + \
        [("poisson-colmap", 0.0), ("poisson-open3d", 0.0), ("poisson-open3d-trim", 0.0)]
    print("| mesh | voxel (m) | vertices | triangles | median (mm) | 90 % (mm) | within 2 cm | within 5 cm | "
          "s | peak RSS MB (after imports) |")
    print("|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|")
    with tempfile.TemporaryDirectory() as tmp:
        for k, (method, vox) in enumerate(runs):
            out = Path(tmp) / f"{k}.ply"
            res = subprocess.run([sys.executable, __file__, "--mvs", str(args.mvs), "--worker", method, str(out),
                                  str(vox)], capture_output=True, text=True, check=True)
            info = json.loads(res.stdout.strip().splitlines()[-1])
            s = score(out, features)
            voxel = f"{info['voxel']:.4f}" if "voxel" in info else "-"
            print(f"| {method} | {voxel} | {s['vertices']} | {s['triangles']} | {s['median_mm']:.1f} | "
                  f"{s['p90_mm']:.1f} | {s['within2']:.1%} | {s['within5']:.1%} | {info['seconds']:.1f} | "
                  f"{info['peak_mb']:.0f} ({info['base_mb']:.0f}) |", flush=True)


if __name__ == "__main__":
    main()
