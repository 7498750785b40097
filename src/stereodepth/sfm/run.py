"""Structure from motion on photos alone, through COLMAP (pycolmap, the ``mesh`` extra) on the CPU.

The stages are COLMAP's (Schönberger & Frahm, "Structure-from-motion revisited", CVPR 2016):

1. SIFT features per image (Lowe, IJCV 2004), each image's camera seeded with a focal prior: the EXIF focal length
   where the file has one, else ``1.2 · max(width, height)`` (COLMAP's default factor);
2. matching of image pairs (all pairs, consecutive frames, GPS neighbours or vocabulary-tree neighbours, see
   :func:`stereodepth.sfm.inputs.choose_matcher`), each pair verified by a RANSAC two-view geometry;
3. mapping: incremental (register one image at a time by absolute pose, triangulate, bundle-adjust) or global
   (rotation averaging, then global positioning, then one bundle adjustment: GLOMAP, Pan et al., ECCV 2024);
4. a last bundle adjustment that also frees the principal point of every camera shared by at least
   ``MIN_IMAGES_FOR_PRINCIPAL_POINT`` registered images (:func:`refine_principal_points`).

COLMAP holds the principal point at the image centre while it maps, because one image constrains it poorly (it
trades off against the rotation and the focal length). Once a camera is shared by many registered images with
overlapping tracks it is well constrained (Hartley & Zisserman, "Multiple View Geometry", 2nd ed., §18.1 on
self-calibration from several views), and a real lens's principal point is rarely at the centre: on fountain-P11
it sits 5 px (at half size) away, which the poses cannot absorb, and the dense depth maps lose accuracy.

Every output is staged (:func:`stereodepth.io.atomic.staged_outputs`) and moved into place only when the model is
good enough, so a failed run leaves ``out`` as it was. ``out`` receives ``sparse/`` (COLMAP binary cameras.bin,
images.bin, points3D.bin: the largest model), ``database.db`` (features and matches, reusable by COLMAP),
``sfm_top_view.png`` (see :mod:`stereodepth.sfm.figure`), ``sfm_summary.json`` and ``images``, a link to the
photos' folder so that ``read_scene(out)`` finds them.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ..errors import InvalidInputError
from ..io.atomic import StagedOutputs, staged_outputs
from .inputs import Photos, check_single_camera, choose_matcher, list_photos

CAMERA_MODES = ("single", "per-image")
MAPPERS = ("incremental", "global")
#: camera models SfM may fit; the radial ones need undistortion before dense matching (mvs/undistort.py)
CAMERA_MODELS = ("SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL", "RADIAL", "OPENCV", "FULL_OPENCV")
#: a camera's principal point is freed in the last bundle adjustment only when this many registered images share it
MIN_IMAGES_FOR_PRINCIPAL_POINT = 3


@dataclass(frozen=True)
class SfMOptions:
    """Settings of :func:`run_sfm`.

    Attributes:
        matcher: auto, exhaustive, sequential, spatial (needs GPS in the EXIF) or vocabtree (needs ``vocab_tree``).
        mapper: incremental or global.
        camera_mode: single (one shared camera, all images of one size) or per-image.
        camera_model: the COLMAP model fitted (default SIMPLE_RADIAL, COLMAP's: f, cx, cy, k).
        max_image_size: SIFT runs on images downscaled to this longest side (-1: full size); the model is at full
            size either way.
        max_features: SIFT features kept per image.
        vocab_tree: a vocabulary tree file for vocabtree matching (and loop closure in sequential matching).
        min_registered: the share of images that must be registered, else the run fails naming the others.
        threads: worker threads (-1: all cores).
        seed: the random seed of RANSAC and mapping (same inputs, same seed: the same model).
        verbose: let COLMAP log its progress to stderr (off: only fatal messages).
        refine_principal_point: after mapping, one more bundle adjustment that also refines the principal point of
            each camera shared by at least ``MIN_IMAGES_FOR_PRINCIPAL_POINT`` registered images (the others keep
            theirs at the image centre).
    """
    matcher: str = "auto"
    mapper: str = "incremental"
    camera_mode: str = "single"
    camera_model: str = "SIMPLE_RADIAL"
    max_image_size: int = -1
    max_features: int = 8192
    vocab_tree: Path | None = None
    min_registered: float = 0.5
    threads: int = -1
    seed: int = 0
    verbose: bool = False
    refine_principal_point: bool = True


@dataclass
class SfMResult:
    """What :func:`run_sfm` built: the model folder, which images were registered, and its quality."""
    model: Path
    registered: list[str]
    unregistered: list[str]
    matcher: str
    mean_reprojection_error: float
    mean_track_length: float
    points: int
    focal_prior: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)

    def summary(self) -> str:
        n = len(self.registered) + len(self.unregistered)
        text = (f"registered {len(self.registered)}/{n} images, {self.points} points, mean reprojection error "
                f"{self.mean_reprojection_error:.3f} px, mean track length {self.mean_track_length:.2f} "
                f"({self.matcher} matching; focal prior from EXIF for {self.focal_prior.get('exif', 0)} "
                f"camera(s), from the image size for {self.focal_prior.get('image size', 0)}; "
                + ", ".join(f"{k} {v:.1f} s" for k, v in self.seconds.items()) + ")")
        if self.unregistered:
            text += "; not registered: " + ", ".join(self.unregistered)
        return text


def check_options(options: SfMOptions) -> None:
    """Refuse bad settings before any work."""
    if options.camera_mode not in CAMERA_MODES:
        raise InvalidInputError(f"unknown --camera-mode {options.camera_mode!r}; use single or per-image")
    if options.mapper not in MAPPERS:
        raise InvalidInputError(f"unknown --mapper {options.mapper!r}; use incremental or global")
    if options.camera_model not in CAMERA_MODELS:
        raise InvalidInputError(f"unknown --camera-model {options.camera_model!r}; use one of "
                                f"{', '.join(CAMERA_MODELS)}")
    if options.max_image_size == 0 or options.max_image_size < -1:
        raise InvalidInputError(f"--max-image-size must be a positive pixel count or -1, got "
                                f"{options.max_image_size}")
    if options.max_features < 100:
        raise InvalidInputError(f"--max-features must be >= 100, got {options.max_features}")
    if not 0 < options.min_registered <= 1:
        raise InvalidInputError(f"min_registered must be in (0, 1], got {options.min_registered}")


def prepare(images, options: SfMOptions) -> tuple[Photos, str]:
    """Check the photos and options together (no pycolmap work): the photos and the matcher to run."""
    check_options(options)
    photos = list_photos(images)
    if options.camera_mode == "single":
        check_single_camera(photos)
    return photos, choose_matcher(options.matcher, photos, options.vocab_tree)


def _pycolmap():
    from ..mvs.mesh import require_pycolmap

    return require_pycolmap()


def _extract(pc, db: Path, photos: Photos, options: SfMOptions) -> dict:
    reader = pc.ImageReaderOptions()
    reader.camera_model = options.camera_model
    extraction = pc.FeatureExtractionOptions()
    extraction.max_image_size = options.max_image_size
    extraction.num_threads = options.threads
    extraction.sift.max_num_features = options.max_features
    mode = pc.CameraMode.SINGLE if options.camera_mode == "single" else pc.CameraMode.PER_IMAGE
    pc.extract_features(db, photos.folder, image_names=list(photos.names), camera_mode=mode,
                        reader_options=reader, extraction_options=extraction, device=pc.Device.cpu)
    database = pc.Database.open(db)
    try:
        cameras = database.read_all_cameras()
        priors = database.num_pose_priors()
    finally:
        database.close()
    exif = sum(bool(c.has_prior_focal_length) for c in cameras)
    return {"exif": exif, "image size": len(cameras) - exif, "gps": priors}


def _match(pc, db: Path, matcher: str, options: SfMOptions, gps: int) -> None:
    matching = pc.FeatureMatchingOptions()
    matching.num_threads = options.threads
    verify = pc.TwoViewGeometryOptions()
    verify.ransac.random_seed = options.seed
    kw = dict(matching_options=matching, verification_options=verify, device=pc.Device.cpu)
    if matcher == "exhaustive":
        pc.match_exhaustive(db, **kw)
    elif matcher == "sequential":
        pairing = pc.SequentialPairingOptions()
        if options.vocab_tree is not None:
            pairing.loop_detection = True
            pairing.vocab_tree_path = Path(options.vocab_tree)
        pc.match_sequential(db, pairing_options=pairing, **kw)
    elif matcher == "spatial":
        if gps == 0:
            raise InvalidInputError("--matcher spatial needs GPS positions in the images' EXIF, and none has one; "
                                    "use --matcher exhaustive or sequential")
        pc.match_spatial(db, **kw)
    else:
        pairing = pc.VocabTreePairingOptions()
        pairing.vocab_tree_path = Path(options.vocab_tree)
        pc.match_vocabtree(db, pairing_options=pairing, **kw)


def _map(pc, db: Path, photos: Photos, work: Path, options: SfMOptions) -> dict:
    work.mkdir()
    if options.mapper == "global":
        opts = pc.GlobalPipelineOptions()
        opts.random_seed = options.seed
        opts.num_threads = options.threads
        return pc.global_mapping(db, photos.folder, work, opts)
    opts = pc.IncrementalPipelineOptions()
    opts.random_seed = options.seed
    opts.num_threads = options.threads
    opts.min_model_size = 2
    return pc.incremental_mapping(db, photos.folder, work, opts)


def run_sfm(images, out, options: SfMOptions = SfMOptions(), progress=None) -> SfMResult:
    """Structure from motion on the photos in the folder ``images``; the model and its by-products go to ``out``
    (see the module docstring). ``progress(stage)`` is called as each stage starts.

    Raises InvalidInputError for bad options or photos (before any work) and when fewer than
    ``options.min_registered`` of the images are registered (naming them); ``out`` is then untouched.
    """
    photos, matcher = prepare(images, options)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"output {out} exists and is not a folder")
    pc = _pycolmap()
    pc.set_random_seed(options.seed)
    level = pc.logging.minloglevel
    if not options.verbose:
        pc.logging.minloglevel = 3  # FATAL only: the CLI's one-line errors stay one line
    try:
        with staged_outputs() as stage, tempfile.TemporaryDirectory(prefix="stereodepth-sfm-") as mapping:
            db, seconds = stage.file(out / "database.db"), {}
            t = time.perf_counter()
            if progress:
                progress("features")
            focal = _extract(pc, db, photos, options)
            seconds["features"], t = time.perf_counter() - t, time.perf_counter()
            if progress:
                progress("matching")
            _match(pc, db, matcher, options, focal["gps"])
            seconds["matching"], t = time.perf_counter() - t, time.perf_counter()
            if progress:
                progress("mapping")
            models = _map(pc, db, photos, Path(mapping) / "models", options)
            best = max(models.values(), key=lambda r: r.num_reg_images(), default=None)
            seconds["mapping"], t = time.perf_counter() - t, time.perf_counter()
            if best is not None and options.refine_principal_point and refine_principal_points(pc, best):
                seconds["principal point"] = time.perf_counter() - t
            result = _write(stage, out, photos, best, matcher, focal, seconds, options)
    finally:
        pc.logging.minloglevel = level
    _link_images(out, photos.folder)
    return result


def refine_principal_points(pc, reconstruction) -> bool:
    """Bundle-adjust ``reconstruction`` (a pycolmap Reconstruction, in place) with the principal point free for
    every camera that at least ``MIN_IMAGES_FOR_PRINCIPAL_POINT`` registered images share; the other cameras'
    intrinsics are held as they are. Poses, points, focal lengths and distortion are refined as in COLMAP's
    global bundle adjustment, with the gauge fixed by two cameras. Returns False (and changes nothing) when no
    camera qualifies."""
    from collections import Counter

    images = list(reconstruction.reg_image_ids())
    shared = Counter(reconstruction.images[i].camera_id for i in images)
    free = {c for c, n in shared.items() if n >= MIN_IMAGES_FOR_PRINCIPAL_POINT}
    if not free:
        return False
    options = pc.BundleAdjustmentOptions()
    options.refine_principal_point = True
    options.print_summary = False
    config = pc.BundleAdjustmentConfig()
    for i in images:
        config.add_image(i)
    for c in shared:
        if c not in free:
            config.set_constant_cam_intrinsics(c)
    config.fix_gauge(pc.BundleAdjustmentGauge.TWO_CAMS_FROM_WORLD)
    pc.create_default_bundle_adjuster(options, config, reconstruction).solve()
    return True


def _write(stage: StagedOutputs, out: Path, photos: Photos, best, matcher: str, focal: dict, seconds: dict,
           options: SfMOptions) -> SfMResult:
    from ..io.atomic import atomic_write_bytes
    from ..io.images import write_image
    from .figure import top_view

    registered = sorted(best.images[i].name for i in best.reg_image_ids()) if best is not None else []
    missing = [n for n in photos.names if n not in set(registered)]
    need = max(2, int(round(options.min_registered * len(photos) + 0.499999)))
    if len(registered) < need:
        raise InvalidInputError(
            f"only {len(registered)} of {len(photos)} images could be registered (needed {need}): the images "
            f"share too few features; not registered: {', '.join(missing[:20])}"
            + (f" and {len(missing) - 20} more" if len(missing) > 20 else ""))
    best.write(stage.folder(out / "sparse"))
    result = SfMResult(out / "sparse", registered, missing, matcher, float(best.compute_mean_reprojection_error()),
                       float(best.compute_mean_track_length()), int(best.num_points3D()), focal, seconds)
    write_image(stage.file(out / "sfm_top_view.png"), top_view(best))
    info = asdict(result) | {"model": "sparse", "options": {k: str(v) for k, v in asdict(options).items()}}
    atomic_write_bytes(stage.file(out / "sfm_summary.json"), (json.dumps(info, indent=2) + "\n").encode())
    return result


def _link_images(out: Path, photos_folder: Path) -> None:
    """``out/images``: a link to the photos (kept when it is a real folder)."""
    link = out / "images"
    if link.is_symlink():
        link.unlink()
    if not link.exists():
        os.symlink(photos_folder.resolve(), link, target_is_directory=True)
