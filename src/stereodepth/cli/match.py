"""``stereodepth match``: disparity (and optionally depth, a point cloud and a picture) of a rectified pair."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Optional

import typer

from ..errors import InvalidInputError
from .common import (check_input_file, check_output_file, check_rerun, config_option, console, guarded,
                     load_scipy_blas_directly, min_disparity_option, network_method_option, parse_size, preset_option,
                     progress_bar, rerun_connect_option, rerun_option, rerun_url_option, swap_option)

if TYPE_CHECKING:
    from ..pipeline import Pipeline

# Only typer and the light registry at import: the pipeline, its kernels, the readers and writers are imported in
# the command, so `stereodepth --help` and every other command start without them.


def build_pipeline(preset: str, config: Optional[Path], cost: Optional[str], aggregation: Optional[str],
                   optimizer: Optional[str], downscale: Optional[int] = None) -> "Pipeline":
    """The preset (or the TOML config), with any stage's method swapped for another at its registered defaults
    (:meth:`stereodepth.Pipeline.with_methods`: a swapped cost keeps ``out_of_view`` and brings its own tuned
    SGM penalties)."""
    from ..pipeline import Pipeline

    pipe = Pipeline.from_toml(config) if config is not None else Pipeline.preset(preset)
    pipe = pipe.with_methods(cost=cost or None, aggregation=aggregation or None, optimizer=optimizer or None)
    if downscale is not None:
        pipe.downscale = downscale
    pipe.validate()
    return pipe


@guarded
def match_command(
    left: Path = typer.Argument(..., help="Left (reference) image of a rectified pair."),
    right: Path = typer.Argument(..., help="Right image."),
    output: Path = typer.Option(..., "-o", "--output", help="Disparity output: .pfm, .png (KITTI 16-bit) or .npy."),
    max_disparity: Optional[int] = typer.Option(None, "--max-disparity", "-D",
                                                help="Largest disparity searched (default: calib ndisp - 1)."),
    # the pipeline's options, the same as `batch`'s: typer takes one parameter per option, so both list them; each
    # is defined once in cli/common.py
    min_disparity: int = min_disparity_option(),
    preset: str = preset_option(),
    config: Optional[Path] = config_option(),
    cost: Optional[str] = swap_option("cost"),
    aggregation: Optional[str] = swap_option("aggregation"),
    optimizer: Optional[str] = swap_option("optimizer"),
    downscale: Optional[int] = typer.Option(None, "--downscale", help="Match the pair shrunk by this factor."),
    bit_depth: Optional[int] = typer.Option(None, "--bit-depth",
                                            help="Significant bits of 16-bit images (e.g. 12; default 16)."),
    calib: Optional[Path] = typer.Option(None, "--calib", help="Middlebury calib.txt (range, depth, cloud)."),
    dense: bool = typer.Option(False, "--dense", help="Fill holes so that every pixel has a disparity."),
    memory_budget: Optional[str] = typer.Option(
        None, "--memory-budget", help="Memory the cost volumes may take, e.g. 1GB, 512MiB (default 4 GiB)."),
    tiling: bool = typer.Option(True, "--tiling/--no-tiling", help="Past the budget, match in overlapping tiles "
                                "(default) or refuse with the estimate."),
    depth: Optional[Path] = typer.Option(None, "--depth", help="Also write depth (PFM, baseline units); needs --calib."),
    cloud: Optional[Path] = typer.Option(None, "--cloud", help="Also write a coloured point cloud (PLY); needs --calib."),
    viz: Optional[Path] = typer.Option(None, "--viz", help="Also write the figure (PNG): left image, disparity with "
                                       "a colour bar, and with --gt the error map (docs/cli.md)."),
    gt: Optional[Path] = typer.Option(None, "--gt", help="Ground-truth disparity (PFM, KITTI PNG, NPY) for the "
                                      "--viz error map and its share off by > 2 px."),
    # the Rerun options of every command that logs to Rerun (one typer parameter each; defined in cli/common.py)
    rerun: Optional[Path] = rerun_option(),
    rerun_connect: bool = rerun_connect_option(),
    rerun_url: Optional[str] = rerun_url_option(),
    method: str = network_method_option(),
    weights: Optional[str] = typer.Option(None, "--weights", help="Network weights: a registry name (see "
                                          "`stereodepth weights list`) or a checkpoint file."),
    device: str = typer.Option("cpu", "--device", help="Where a network runs: cpu or cuda."),
    mono: Optional[str] = typer.Option(None, "--mono", help="Fill what stereo leaves invalid from a monocular "
                                       "model (folder or hub id), aligned to the stereo (needs the mono extra)."),
) -> None:
    """Compute the disparity map of a rectified stereo pair.

    Examples:

      stereodepth match im0.png im1.png -o disp.pfm --max-disparity 128

      stereodepth match im0.png im1.png -o disp.pfm --calib calib.txt --dense --depth depth.pfm --cloud cloud.ply

      stereodepth match im0.png im1.png -o disp.png -D 64 --preset fast --viz figure.png --gt disp0GT.pfm

      stereodepth match im0.png im1.png -o disp.pfm --calib calib.txt --rerun match.rrd

      stereodepth match left.png right.png -o disp.pfm -D 191 --method psmnet --weights psmnet-kitti2015

      stereodepth match im0.png im1.png -o disp.pfm --calib calib.txt --mono depth-anything/Depth-Anything-V2-Small-hf
    """
    from ..io import read_calib, read_image, staged_outputs, write_depth, write_disparity, write_ply
    from ..io.disparity import DISPARITY_FORMATS

    check_input_file(left, "left image")
    check_input_file(right, "right image")
    check_output_file(output, "--output", DISPARITY_FORMATS)
    check_output_file(depth, "--depth", (".pfm",))
    check_output_file(cloud, "--cloud", (".ply",))
    check_output_file(viz, "--viz", (".png",))
    check_input_file(gt, "--gt")
    if gt is not None and viz is None:
        raise InvalidInputError("--gt is for the --viz figure's error map; add --viz FIGURE.png")
    rerun_url = check_rerun(rerun, rerun_connect, rerun_url)
    targets = [p.resolve() for p in (output, depth, cloud, viz, rerun) if p is not None]
    if len(set(targets)) != len(targets):
        raise InvalidInputError("two outputs (-o, --depth, --cloud, --viz, --rerun) name the same file; give each "
                                "its own")
    budget = parse_size(memory_budget, "--memory-budget") if memory_budget is not None else None
    if downscale is not None and downscale < 1:
        raise InvalidInputError(f"--downscale must be 1 or more, got {downscale}")
    if bit_depth is not None and not 1 <= bit_depth <= 16:
        raise InvalidInputError(f"--bit-depth must be in 1..16, got {bit_depth}")
    cal = read_calib(calib) if calib is not None else None
    if (depth is not None or cloud is not None) and cal is None:
        raise InvalidInputError("--depth and --cloud need the camera geometry: pass --calib calib.txt")
    if max_disparity is None:
        if cal is None or cal.ndisp is None:
            raise InvalidInputError("no disparity range: pass --max-disparity N, or --calib with an ndisp field")
        max_disparity = int(cal.ndisp) - 1
    from ..images import validate_disparity_range, validate_pair
    from ..learned.network_method import NETWORKS

    if method not in ("pipeline", "mccnn") and method not in NETWORKS:
        raise InvalidInputError(f"unknown --method {method!r}; use pipeline, mccnn or a network: "
                                f"{', '.join(NETWORKS)}")
    network = method not in ("pipeline", "mccnn")
    if network:
        from ..learned.network_method import check_network_range

        check_network_range(method, max_disparity, min_disparity)  # a range the network cannot serve, in flags
    left_img, right_img = read_image(left), read_image(right)  # the pair is checked before any model loads
    validate_pair(left_img, right_img)
    gt_disp = _read_gt(gt, left_img.shape[:2]) if gt is not None else None
    if not network:  # a network pads the pair to its own range (check_network_range above)
        validate_disparity_range(max_disparity, min_disparity, left_img.shape[1])
    if method == "mccnn":
        preset = "mccnn"
    if network:
        stages = [o for o, v in (("--config", config), ("--cost", cost), ("--aggregation", aggregation),
                                 ("--optimizer", optimizer), ("--downscale", downscale)) if v is not None]
        if stages:
            raise InvalidInputError(f"{', '.join(stages)} configure the pipeline; --method {method} is an "
                                    "end-to-end network (drop them, or use --method pipeline)")
    # before Numba's first dispatch (~0.1 CPU-s less start-up); undone once the pair is matched
    restore_imports = (lambda: None) if network else load_scipy_blas_directly()
    pipe = None if network else build_pipeline(preset, config, cost, aggregation, optimizer, downscale)
    if pipe is not None and weights is not None:
        _use_weights(pipe, weights, device)
    if mono is not None:
        if network:
            raise InvalidInputError("--mono fuses with the pipeline's stereo; it does not combine with --method "
                                    f"{method}")
        from ..mono.models import cached_model
        from ..refine.mono_fusion import check_fuse_settings

        pipe.fuse = check_fuse_settings({**(pipe.fuse or {}), "mono": mono, "device": device})
        cached_model(mono, device)  # a bad model folder fails here, before any matching
    if network:
        from ..images import validate_pair
        from ..learned.network_method import cached_network, choose_downscale

        validate_pair(left_img, right_img)
        choose_downscale(method, *left_img.shape[:2], max_disparity, budget)  # too small or too big: before loading
        model = cached_network(method, weights, device)
    elif optimizer and not pipe.refinement.left_right_check and build_pipeline(
            preset, config, None, None, None).refinement.left_right_check:
        console.print(f"note: optimizer {optimizer} returns no cost volume: the left-right check and the "
                      "uniqueness ratio are off", highlight=False, soft_wrap=True)
    label = f"matching ({method if network else (config or preset)})"
    if method == "raft":
        label = "RAFT-Stereo update iterations"
    with progress_bar(label) as bar:
        t0 = time.perf_counter()
        if network:
            from ..learned.network_method import match_network

            disp = match_network(left_img, right_img, method, max_disparity, min_disparity, memory_budget=budget,
                                 model=model, progress=lambda done, total: bar.update(completed=done, total=total))
        else:
            disp = pipe.run(left_img, right_img, max_disparity, min_disparity, dense=dense, bit_depth=bit_depth,
                            memory_budget=budget, tiling=tiling,
                            progress=lambda done, total: bar.update(completed=done, total=total))
        elapsed = time.perf_counter() - t0
    restore_imports()
    with staged_outputs() as stage:  # every output appears at the end, or none (a failing --cloud keeps no -o)
        write_disparity(stage.file(output), disp)
        logging = rerun is not None or rerun_url is not None
        z = points = colours = None
        if cal is not None and (depth is not None or cloud is not None or logging):
            from ..depth import disparity_to_depth, disparity_to_points

            z = disparity_to_depth(disp, cal.focal, cal.baseline, cal.doffs)
            points, colours = disparity_to_points(disp, cal, image=left_img, bit_depth=bit_depth)
        if depth is not None:
            write_depth(stage.file(depth), z)
        if cloud is not None:
            write_ply(stage.file(cloud), points, colours)
        if viz is not None:
            from ..viz.figure import match_figure, write_figure

            vmin = cal.vmin if cal is not None and cal.vmin is not None else None
            vmax = cal.vmax if cal is not None and cal.vmax is not None else None
            write_figure(stage.file(viz), match_figure(left_img, disp, gt_disp, vmin=vmin, vmax=vmax))
        if logging:
            from ..interop.rerun import log_stereo, rerun_log

            with rerun_log(stage.file(rerun) if rerun is not None else None, rerun_url, "stereodepth match") as log:
                log_stereo(log, left_img, right_img, disp, cal, z, points, colours)
                log.timing("match", elapsed)
    written = [p for p in (output, depth, cloud, viz, rerun) if p is not None]
    valid = 100.0 * float((disp == disp).mean())
    console.print(f"{disp.shape[1]}x{disp.shape[0]}, disparities {min_disparity}..{max_disparity}: "
                  f"{valid:.1f}% valid in {elapsed:.2f} s")
    for path in written:
        console.print(f"  wrote {path}")


def _read_gt(path: Path, shape: tuple[int, int]):
    """The ``--gt`` disparity (NaN where unknown), which must have the left image's size."""
    import numpy as np

    from ..io.disparity import read_disparity

    gt = np.asarray(read_disparity(path), np.float32)
    gt[~np.isfinite(gt)] = np.nan
    if gt.shape != tuple(shape):
        raise InvalidInputError(f"--gt {path} is {gt.shape[1]}x{gt.shape[0]} but the left image is "
                                f"{shape[1]}x{shape[0]}")
    return gt


def _use_weights(pipe: "Pipeline", weights: str, device: str) -> None:
    """Give the pipeline's learned cost (``--method mccnn``) the checkpoint ``weights``, loaded now: a name that
    does not exist, a missing file or another architecture's checkpoint fails before any matching."""
    if pipe.cost.method not in ("mccnn_fast", "mccnn_accurate", "mccnn_fast_onnx"):
        raise InvalidInputError(f"--weights is for a learned cost or network; the pipeline's cost "
                                f"{pipe.cost.method} has none (use --method mccnn, psmnet, gcnet or raft)")
    pipe.cost.params["weights"] = weights
    if pipe.cost.method == "mccnn_fast_onnx":
        from ..learned.weights import resolve

        resolve(weights)
    else:
        from ..learned.mccnn.cost import load_network

        pipe.cost.params["device"] = device
        load_network(weights, pipe.cost.method, device)
    pipe.validate()
