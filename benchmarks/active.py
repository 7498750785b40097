"""Depth from light and view morphing: every study of issue 14, one table each, in one process.

    PYTHONPATH=src python benchmarks/active.py                       # all sections, ~5 min on 2 busy cores
    PYTHONPATH=src python benchmarks/active.py --only ps,integration --data ../shared/data

Sections (``--only``, comma-separated):

- ``ps``: DiLiGenT ball (96 lights): mean angular error of Woodham least squares and the trimmed robust method.
- ``integration``: the 9 DiLiGenT objects (GT normal maps, GT depth, K): perspective Frankot-Chellappa, masked
  Poisson (gradient form, and the multiplied form for comparison) and bilateral normal integration; mean absolute depth error (mm, GT units) after fitting the scale that
  log-depth integration leaves; time per object.
- ``morph``: Middlebury 2001 scenes with 9 views: morph im2 and im6 at S = 0.5 and compare with the real im4 (PSNR,
  SSIM over the whole image, gray for SSIM): ours (core matcher ``default`` preset, dense, both views), a
  cross-dissolve, and the same morph with the GT disparities (disp2 / disp6; their unknown pixels are holes).
- ``sl``: structured light on the simulator: Gray-code exactness (noise-free) and errors against noise, defocus,
  ambient light; phase shifting: depth error against noise, number of frequencies and steps; random dots with the
  core matcher; decoding agreement with OpenCV's ``structured_light.GrayCodePattern`` on the same images.
- ``tof``: CW ToF on the simulator: distance error against noise for one and two frequencies (wrong-wrap rate),
  multipath bias against the second path's strength, flying pixels found at edges.

Datasets: DiLiGenT (Shi et al., CVPR 2016; normals/depth copies from Cao et al. ECCV 2022's repository, data only),
Middlebury 2001 (Scharstein & Szeliski, IJCV 2002).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

SECTIONS = ("ps", "integration", "morph", "sl", "tof")


def table(title: str, header: list[str], rows: list[list]) -> None:
    print(f"\n### {title}\n")
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for r in rows:
        print("| " + " | ".join(f"{v:.4g}" if isinstance(v, float) else str(v) for v in r) + " |")
    sys.stdout.flush()


def section_ps(data: Path) -> None:
    from stereodepth.active import photometric as ps
    from stereodepth.active.diligent import read_diligent
    from stereodepth.geometry.normals import angular_error

    s = read_diligent(data / "photometric" / "diligent_ball")
    rows = []
    for name, fn in (("least squares (Woodham)", ps.least_squares), ("robust (trimmed 30 % / 30 %)", ps.robust)):
        t = time.perf_counter()
        res = fn(s.images, s.lights, s.mask)
        dt = time.perf_counter() - t
        err = angular_error(res.normals, s.normals_gt, s.mask)
        rows.append([name, float(np.nanmean(err)), float(np.nanmedian(err)), float(np.nanpercentile(err, 90)), dt])
    table("Photometric stereo on DiLiGenT ball (96 lights, 15 791 pixels)",
          ["method", "mean angular error (deg)", "median (deg)", "90th pct (deg)", "time (s)"], rows)


def section_integration(data: Path) -> None:
    from stereodepth.active.diligent import read_mask, read_normal_png
    from stereodepth.active.integration import bilateral, fit_offset_scale, frankot_chellappa, poisson

    root = data / "photometric" / "diligent_normals_depth"
    def poisson_multiplied(n, m, K):
        return poisson(n, m, K, form="multiplied")

    methods = (("Frankot-Chellappa", frankot_chellappa), ("Poisson", poisson),
               ("Poisson, multiplied form", poisson_multiplied), ("bilateral (BiNI)", bilateral))
    rows, wins, wins_bini = [], 0, 0
    objects = sorted(p.name for p in root.iterdir() if p.is_dir())
    for obj in objects:
        n = read_normal_png(root / obj / "normal_map.png")
        m = read_mask(root / obj / "mask.png")
        K = np.loadtxt(root / obj / "K.txt")
        zg = np.load(root / obj / "depth_gt.npz")["depth_gt"]
        row = [obj, int(m.sum())]
        errs = []
        for _, fn in methods:
            t = time.perf_counter()
            z = fn(n, m, K)
            dt = time.perf_counter() - t
            e = float(np.mean(np.abs(fit_offset_scale(z, zg, m) - zg)[m]))
            errs.append(e)
            row += [e, dt]
        wins += errs[1] < errs[0]
        wins_bini += errs[3] < errs[0]
        rows.append(row)
    mean = ["mean", ""] + [float(np.mean([r[2 + i] for r in rows])) for i in range(2 * len(methods))]
    table("Normal integration on 9 DiLiGenT objects (perspective, GT normals; MAE in mm after the scale fit)",
          ["object", "pixels"] + [h for name, _ in methods for h in (f"{name} MAE", "s")], rows + [mean])
    print(f"\nbelow Frankot-Chellappa: Poisson on {wins}, bilateral on {wins_bini} of {len(objects)} objects")


def section_morph(data: Path) -> None:
    from skimage.metrics import peak_signal_noise_ratio, structural_similarity

    from stereodepth.datasets.middlebury2001 import SCENES_2001
    from stereodepth.io.images import read_image
    from stereodepth.pipeline import match
    from stereodepth.synthesis.morph import cross_dissolve, morph, right_disparity

    root = data / "middlebury2001"

    def gt(path):
        v = read_image(path).astype(np.float32)
        return np.where(v > 0, v / 8.0, np.nan).astype(np.float32)

    def score(img, ref):
        a = np.clip(np.round(img), 0, 255).astype(np.uint8)
        p = peak_signal_noise_ratio(ref, a, data_range=255)
        s = structural_similarity(ref.mean(axis=2), a.mean(axis=2).astype(np.float64), data_range=255)
        return p, s

    rows = []
    for scene in ("venus", "barn1", "barn2", "bull", "poster", "sawtooth"):
        L, R, M = (read_image(root / scene / f"im{i}.ppm") for i in (2, 6, 4))
        D = SCENES_2001[scene][1]
        t = time.perf_counter()
        dl = match(L, R, D, dense=True)
        dr = right_disparity(L, R, D, dense=True)
        t_match = time.perf_counter() - t
        t = time.perf_counter()
        ours = morph(L, R, 0.5, dl, dr)
        t_morph = time.perf_counter() - t
        gtm = morph(L, R, 0.5, gt(root / scene / "disp2.pgm"), gt(root / scene / "disp6.pgm"))
        cd = cross_dissolve(L, R, 0.5)
        rows.append([scene, *score(ours, M), *score(cd, M), *score(gtm, M), t_match, t_morph])
    mean = ["mean"] + [float(np.mean([r[i] for r in rows])) for i in range(1, 9)]
    table("View morphing im2 + im6 -> im4 (S = 0.5), Middlebury 2001",
          ["scene", "ours PSNR (dB)", "ours SSIM", "cross-dissolve PSNR", "cross-dissolve SSIM", "GT-disparity PSNR",
           "GT-disparity SSIM", "2 matches (s)", "morph (s)"], rows + [mean])


def _sl_gray(rig, kind, capture):
    from stereodepth.active.structured_light import gray_code as gc
    from stereodepth.active.structured_light import simulator as sim

    W = int(round(rig.K_cam[0, 2] * 2 + 1))
    H = int(round(rig.K_cam[1, 2] * 2 + 1))
    z = sim.scene_depth(kind, W, H, K=rig.K_cam)
    xp, _ = sim.projector_coordinates(z, rig)
    gt = np.floor(xp + 0.5)
    inside = (gt >= 0) & (gt < W)
    col = gc.decode(sim.render_sequence(gc.patterns(W, H), z, rig, capture), W, min_contrast=0.02)
    ok = inside & (col >= 0)
    return float((col[inside] == gt[inside]).mean()), float(np.mean(np.abs(col[ok] - gt[ok]))), float(ok.mean() /
                                                                                                      inside.mean())


def _sl_phase(rig, kind, capture, periods, steps):
    from stereodepth.active.structured_light import phase_shift as ps
    from stereodepth.active.structured_light import simulator as sim
    from stereodepth.active.structured_light.triangulation import depth_from_columns

    W = int(round(rig.K_cam[0, 2] * 2 + 1))
    H = int(round(rig.K_cam[1, 2] * 2 + 1))
    z = sim.scene_depth(kind, W, H, K=rig.K_cam)
    pats = [sim.cosine_pattern(W, P, 2 * np.pi * k / steps) for P in periods for k in range(steps)]
    col = ps.decode(sim.render_sequence(pats, z, rig, capture), W, periods, steps)
    zz = depth_from_columns(col, rig)
    ok = np.isfinite(zz)
    rel = np.abs(zz - z)[ok] / z[ok]
    rng = float(z.max() - z.min()) if z.max() > z.min() else float(z.max())
    return float(np.mean(np.abs(zz - z)[ok])), 100 * float(np.mean(rel)), 100 * float(np.mean(np.abs(zz - z)[ok])) / rng


def section_sl(data: Path) -> None:
    import cv2

    from stereodepth.active.structured_light import gray_code as gc
    from stereodepth.active.structured_light import random_dots as rd
    from stereodepth.active.structured_light import simulator as sim

    rig = sim.default_rig()
    rows = []
    for kind in sim.SCENES:
        rows.append([kind, "noise-free", *_sl_gray(rig, kind, sim.Capture(noise=0))])
    for noise in (0.01, 0.03, 0.1):
        rows.append(["sphere", f"noise {noise}", *_sl_gray(rig, "sphere", sim.Capture(noise=noise))])
    for blur in (1.0, 2.0):
        rows.append(["sphere", f"defocus {blur} px", *_sl_gray(rig, "sphere", sim.Capture(defocus=blur))])
    for amb in (0.3, 1.0):
        rows.append(["sphere", f"ambient {amb}", *_sl_gray(rig, "sphere", sim.Capture(ambient=amb))])
    table("Gray code (9 bit planes + inverses, 320x240, f 600 px, baseline 150 mm, 800-1200 mm)",
          ["scene", "condition", "column exact (share)", "mean |column error| (px)", "decoded share"], rows)

    rows = []
    periods = (None, 64.0, 16.0)
    for noise in (0.0, 0.005, 0.01, 0.02, 0.05):
        rows.append([f"noise {noise}" + (" (default)" if noise == 0.01 else ""), "3 (2W, 64, 16)", 4,
                     *_sl_phase(rig, "sphere", sim.Capture(noise=noise), periods, 4)])
    rows.append(["noise 0.01", "2 (2W, 16)", 4, *_sl_phase(rig, "sphere", sim.Capture(), (None, 16.0), 4)])
    rows.append(["noise 0.01", "1 (2W)", 4, *_sl_phase(rig, "sphere", sim.Capture(), (None,), 4)])
    rows.append(["noise 0.01", "4 (2W, 64, 16, 8)", 4, *_sl_phase(rig, "sphere", sim.Capture(), (None, 64.0, 16.0,
                                                                                              8.0), 4)])
    for steps in (3, 8):
        rows.append(["noise 0.01", "3 (2W, 64, 16)", steps, *_sl_phase(rig, "sphere", sim.Capture(), periods, steps)])
    rows.append(["noise 0.01, defocus 1.5 px", "3 (2W, 64, 16)", 4,
                 *_sl_phase(rig, "sphere", sim.Capture(defocus=1.5), periods, 4)])
    for amb in (0.3, 1.0):
        rows.append([f"noise 0.01, ambient {amb}", "3 (2W, 64, 16)", 4,
                     *_sl_phase(rig, "sphere", sim.Capture(ambient=amb), periods, 4)])
    table("Phase shifting, sphere scene (range 800-1200 mm)",
          ["condition", "frequencies", "steps", "mean |dz| (mm)", "mean |dz| / z (%)", "mean |dz| / range (%)"], rows)

    rows = []
    for kind in sim.SCENES:
        z = sim.scene_depth(kind, K=rig.K_cam)
        pat = rd.dot_pattern(320, 240)
        img = sim.render_sequence([pat], z, rig, sim.Capture(defocus=0.7))[0]
        ref = sim.render_sequence([pat], np.full_like(z, 1400.0), rig, sim.Capture(defocus=0.7, seed=1))[0]
        t = time.perf_counter()
        zz = rd.depth_from_dots(img, ref, 600.0, 150.0, 1400.0, 64)
        dt = time.perf_counter() - t
        xp, _ = sim.projector_coordinates(z, rig)
        inside = (xp >= 0) & (xp < 320)
        ok = np.isfinite(zz) & inside
        rel = np.abs(zz - z)[ok] / z[ok]
        rows.append([kind, float(ok.sum() / inside.sum()), 100 * float(np.median(rel)), 100 * float(np.mean(rel)),
                     100 * float(np.mean(rel > 0.02)), dt])
    table("Random dots vs a reference plane at 1400 mm, core matcher (default preset), noise 0.01, defocus 0.7 px",
          ["scene", "valid share", "median |dz|/z (%)", "mean |dz|/z (%)", "> 2 % (share, %)", "time (s)"], rows)

    rows = []
    for kind in sim.SCENES:
        w, h = 160, 120
        small = sim.default_rig(w, h, focal=300.0)
        z = sim.scene_depth(kind, w, h, K=small.K_cam)
        g = cv2.structured_light.GrayCodePattern.create(w, h)
        _, pats = g.generate()
        for noise in (0.0, 0.03):
            imgs = [np.round(i * 255).astype(np.uint8) for i in sim.render_sequence(list(pats), z, small,
                                                                                    sim.Capture(noise=noise))]
            t = time.perf_counter()
            ours = gc.decode(imgs[:2 * gc.bit_count(w)], w, min_contrast=5)
            t_ours = time.perf_counter() - t
            t = time.perf_counter()
            theirs = np.full((h, w), -1)
            for y in range(h):
                for x in range(w):
                    err, p = g.getProjPixel(imgs, x, y)
                    if not err:
                        theirs[y, x] = p[0]
            t_cv = time.perf_counter() - t
            both = (ours >= 0) & (theirs >= 0)
            rows.append([kind, noise, float((ours >= 0).mean()), float((theirs >= 0).mean()),
                         float((ours[both] == theirs[both]).mean()), t_ours, t_cv])
    table("Gray-code decoding vs OpenCV structured_light.GrayCodePattern (same rendered images, 160x120)",
          ["scene", "noise", "ours decoded", "OpenCV decoded", "agreement where both decode", "ours (s)",
           "OpenCV getProjPixel loop (s)"], rows)


def section_tof(data: Path) -> None:
    from stereodepth.active.structured_light.simulator import scene_depth
    from stereodepth.active.tof import cw, filters, geometry
    from stereodepth.active.tof import simulator as sim

    K = np.array([[200.0, 0, 79.5], [0, 200.0, 59.5], [0, 0, 1]])
    z = scene_depth("sphere", 160, 120, near=2.0, far=6.0, K=K)
    r = geometry.depth_to_radial(z, K)
    rows = []
    for noise in (1e-4, 1e-3, 3e-3, 1e-2):
        d20, _ = cw.distance(sim.correlation_samples(z, K, 20e6, noise=noise), 20e6)
        d1, _ = cw.distance(sim.correlation_samples(z, K, 80e6, noise=noise), 80e6)
        d2, _ = cw.distance(sim.correlation_samples(z, K, 100e6, noise=noise, seed=1), 100e6)
        du = cw.unwrap_dual(d1, 80e6, d2, 100e6)
        e20, eu = np.abs(d20 - r), np.abs(du - r)
        rows.append([noise, 1000 * float(np.median(e20)), 1000 * float(np.median(eu)),
                     100 * float(np.mean(eu > 0.5)), 100 * float(np.mean(np.abs(d1 - r) > 0.5))])
    table("CW ToF, sphere 2-6 m (radial): distance error vs noise (relative to the 1 m amplitude)",
          ["noise", "20 MHz median |e| (mm)", "80+100 MHz unwrapped median |e| (mm)", "wrong wraps (%)",
           "80 MHz alone: wrapped (%)"], rows)

    rows = []
    flat = np.full((120, 160), 3.0)
    rf = geometry.depth_to_radial(flat, K)
    for alpha in (0.0, 0.1, 0.3, 0.5):
        for extra in (0.5, 2.0):
            d, _ = cw.distance(sim.correlation_samples(flat, K, 20e6, multipath=alpha, multipath_extra=extra), 20e6)
            rows.append([alpha, extra, 1000 * float(np.mean(d - rf))])
    table("CW ToF multipath (20 MHz, plane at 3 m): bias vs the second path's strength and extra length",
          ["second-path strength", "extra path (m)", "mean bias (mm)"], rows)

    K2 = np.array([[400.0, 0, 159.5], [0, 400.0, 119.5], [0, 0, 1]])
    z2 = scene_depth("sphere", 320, 240, near=2.0, far=4.0, K=K2)
    d, amp = cw.distance(sim.correlation_samples(z2, K2, 20e6, supersample=2), 20e6)
    zz = geometry.radial_to_depth(d, K)
    blocks = z2.reshape(120, 2, 160, 2)
    mixed = (blocks.max(axis=(1, 3)) - blocks.min(axis=(1, 3))) > 0.1
    rows = []
    for thr in (0.01, 0.02, 0.05):
        flag = filters.flying_pixels(zz, thr)
        rows.append([thr, int(mixed.sum()), int(flag.sum()), float(flag[mixed].mean()), float(mixed[flag].mean())])
    table("Flying pixels (sphere 2 m before a 4 m wall, 2x2 supersampled pixels)",
          ["threshold (relative)", "mixed pixels", "flagged", "recall", "precision"], rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path(__file__).resolve().parents[1] / ".." / "shared" / "data")
    ap.add_argument("--only", default=",".join(SECTIONS), help=f"comma-separated of {', '.join(SECTIONS)}")
    args = ap.parse_args(argv)
    wanted = [s.strip() for s in args.only.split(",") if s.strip()]
    for s in wanted:
        if s not in SECTIONS:
            ap.error(f"unknown section {s!r}; use {', '.join(SECTIONS)}")
    for s in wanted:
        t = time.perf_counter()
        globals()[f"section_{s}"](args.data.resolve())
        print(f"\n({s}: {time.perf_counter() - t:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
