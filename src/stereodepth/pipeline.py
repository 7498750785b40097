"""The stereo pipeline: matching cost -> aggregation -> optimization -> refinement (Scharstein & Szeliski 2002).

A :class:`Pipeline` names one method per stage with its parameters; any cost combines with any aggregation and any
optimizer. Its configuration round-trips through TOML::

    [images]
    colour = "gray"     # what the cost sees: "gray" or "rgb" (summed over channels)
    downscale = 1       # match the pair shrunk by this factor, then upsample the disparities
    bit_depth = 12      # optional: uint16 data with 12 significant bits (or value_range = [0, 1] for unit floats)

    [cost]
    method = "census"
    window = [9, 7]
    out_of_view = 0.75  # optional: a neutral cost for disparities whose match leaves the image (cost.out_of_view)

    [aggregation]
    method = "none"

    [optimizer]
    method = "sgm"
    paths = 8
    p1 = 7
    p2 = 86

    [refinement]
    subpixel = "parabola"
    left_right_check = true
    ...

Presets: ``fast``, ``default`` and ``accurate`` (see :data:`PRESETS`). Every method name a stage accepts, and what
the pipeline knows about it (its function, bytes per cell for the memory check, whether an optimizer returns a
volume, default parameters, the SGM penalties tuned for each cost), comes from :mod:`stereodepth.registry`, where
plugins add their own; :meth:`Pipeline.with_methods` swaps a stage for another registered method.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Callable, Literal

import numpy as np

from . import registry
from .errors import ConfigError, FileFormatError
from .errors import InvalidInputError, MemoryBudgetError
from .images import intensity_scale, prepare_pair, validate_disparity_range, validate_pair
from .registry import Preset

if TYPE_CHECKING:
    from .refine.chain import Refinement

# The stage modules (Numba kernels), cv2 and the refinement chain are imported where they are used, so that
# ``import stereodepth`` stays light (issue 10, item 3): the registries name each method's module and import it
# on first use.

PresetName = Literal["fast", "default", "accurate"]
ColourSpace = Literal["gray", "rgb", "luv", "lab", "ycbcr"]

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]


@dataclass
class Stage:
    """One stage of the pipeline: a registered method name and its keyword parameters."""

    method: str
    params: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"method": self.method, **self.params}

    @classmethod
    def from_dict(cls, data: dict, stage: str) -> "Stage":
        if not isinstance(data, dict) or "method" not in data:
            raise ConfigError(f"[{stage}] needs a 'method' key")
        params = {k: v for k, v in data.items() if k != "method"}
        return cls(str(data["method"]), params)


def _check_stage(stage: Stage, methods: registry.Registry, name: str, allow_none: bool = False) -> None:
    # the accepted names come from the registry entry (the function's signature minus the stage's data arguments)
    if allow_none and stage.method == "none":
        if stage.params:
            raise ConfigError(f"[{name}] method 'none' takes no parameters, got {sorted(stage.params)}")
        return
    accepted = methods.get_method(stage.method, allow_none=allow_none).parameters(name)
    unknown = [k for k in stage.params if k not in accepted]
    if unknown:
        raise ConfigError(f"{name} method {stage.method!r} has no parameter(s) {', '.join(unknown)}; "
                          f"it accepts {', '.join(accepted) or 'none'}")


def _refinement_class() -> type:
    from .refine.chain import Refinement

    return Refinement


def _default_refinement() -> "Refinement":
    return _refinement_class()()


@dataclass
class Pipeline:
    """cost -> aggregation -> optimizer -> refinement, each swappable.

    Example:
        >>> import numpy as np, stereodepth
        >>> rng = np.random.default_rng(0)
        >>> right = rng.integers(0, 256, (40, 60)).astype(np.uint8)
        >>> left = np.roll(right, 5, axis=1)
        >>> disp = stereodepth.Pipeline.preset("default").run(left, right, max_disparity=15)
        >>> float(np.nanmedian(disp[10:30, 20:50]))
        5.0
    """

    colour: ColourSpace = "gray"
    downscale: int = 1
    bit_depth: int | None = None  # [images] intensity scale, see stereodepth.images; run()'s arguments override
    value_range: tuple[float, float] | None = None
    cost: Stage = field(default_factory=lambda: Stage("census", {"window": [9, 7]}))
    aggregation: Stage = field(default_factory=lambda: Stage("none"))
    optimizer: Stage = field(default_factory=lambda: Stage("sgm", {"paths": 8}))
    refinement: "Refinement" = field(default_factory=_default_refinement)
    fuse: dict | None = None  # [fuse]: fill what stereo does not trust from a monocular prior (refine.mono_fusion)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ConfigError for an unknown method or parameter in any stage."""
        if isinstance(self.downscale, bool) or not isinstance(self.downscale, (int, np.integer)) or self.downscale < 1:
            raise ConfigError(f"images.downscale must be an integer >= 1, got {self.downscale!r}")
        from .cost.colour_space import COLOUR_SPACES

        if self.colour not in COLOUR_SPACES:
            raise ConfigError(f"unknown colour space {self.colour!r}; choose one of {', '.join(COLOUR_SPACES)}")
        try:
            intensity_scale(np.uint16 if self.value_range is None else np.float64, bit_depth=self.bit_depth,
                            value_range=self.value_range)
        except InvalidInputError as exc:
            raise ConfigError(f"[images] {exc}") from None
        _check_stage(self.cost, registry.costs, "cost")
        if "out_of_view" in self.cost.params:
            factor = self.cost.params["out_of_view"]
            if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not 0 <= factor <= 1:
                raise ConfigError(f"cost.out_of_view must be a factor in [0, 1], got {factor!r}")
        _check_stage(self.aggregation, registry.aggregations, "aggregation", allow_none=True)
        _check_stage(self.optimizer, registry.optimizers, "optimizer")
        if self.fuse is not None:
            from .refine.mono_fusion import check_fuse_settings

            check_fuse_settings(self.fuse)
        budget = self.cost.params.get("memory_budget")
        if budget is not None and (isinstance(budget, bool) or not isinstance(budget, (int, np.integer))
                                   or budget <= 0):
            raise ConfigError(f"cost.memory_budget must be a positive number of bytes, got {budget!r}")
        if not registry.optimizers[self.optimizer.method].returns_volume:
            needs = [f"{k} = {v!r}" for k, v in (("left_right_check", self.refinement.left_right_check),
                                                ("uniqueness_ratio", self.refinement.uniqueness_ratio)) if v]
            if needs:
                raise ConfigError(
                    f"optimizer {self.optimizer.method!r} returns no cost volume, which the refinement's "
                    f"{' and '.join(needs)} need; set left_right_check = false and uniqueness_ratio = 0 under "
                    f"[refinement], or use an optimizer with a volume "
                    f"({', '.join(n for n, m in registry.optimizers.items() if m.returns_volume)})")

    def run(self, left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0, *,
            dense: bool = False, bit_depth: int | None = None, value_range: tuple[float, float] | None = None,
            memory_budget: int | None = None, tiling: bool = True,
            progress: Callable[[int, int], None] | None = None) -> np.ndarray:
        """Disparity of the left view, float32 (H, W), NaN where invalid (none with ``dense=True``).

        Parameters:
            left, right: the rectified pair (uint8, uint16 or float; gray or colour), left is the reference.
            max_disparity, min_disparity: the inclusive integer disparity range searched (px).
            dense: fill the holes (``refinement.fill``) so that every pixel has a disparity. Default False.
            bit_depth: integer images: significant bits (e.g. 12 for 12-bit data in uint16). Default: the dtype's.
            value_range: ``(lo, hi)`` of the intensities (e.g. ``(0, 1)`` for unit floats). Default (0, 255) for
                floats. Given, ``bit_depth`` / ``value_range`` replace the pipeline's own (rule:
                :mod:`stereodepth.images`).
            memory_budget: bytes the cost volume and the stages' working arrays may take together. Default:
                ``memory_budget`` under ``[cost]`` if set, else 4 GiB (``cost.volume.DEFAULT_MEMORY_BUDGET``).
                The estimate (each registered method's bytes per cell) is checked before anything is allocated;
                past the budget the pair is matched in overlapping tiles that each fit
                (:func:`stereodepth.tiling.match_tiled`) when tiling is on; otherwise (or when not even
                one tile fits) a MemoryBudgetError gives the estimate and the options that fit.
            tiling: True (default): past the budget (given or the 4 GiB default), match in tiles; False: refuse
                with the estimate instead.
            progress: called as ``progress(done, total)`` during a long optimizer (PatchMatch: after each pass
                over a view); the CLI's progress bar listens here. Default None.
        """
        if bit_depth is None and value_range is None:
            bit_depth, value_range = self.bit_depth, self.value_range
        validate_pair(left, right)
        max_disparity, min_disparity = validate_disparity_range(max_disparity, min_disparity, left.shape[1])
        budget = self._budget(memory_budget)
        if self.downscale > 1:
            return self._run_downscaled(left, right, max_disparity, min_disparity, dense, bit_depth, value_range,
                                        budget, tiling, progress)
        from .cost.colour_space import COLOUR_SPACES
        from .cost.out_of_view import neutral_out_of_view

        pair_optimizer = registry.optimizers[self.optimizer.method]
        if getattr(pair_optimizer.load(), "takes_pair", False):
            left, right = prepare_pair(left, right, bit_depth=bit_depth, value_range=value_range)
            return self._run_on_pair(pair_optimizer, left, right, max_disparity, min_disparity, dense, budget,
                                     progress)
        h, w = left.shape[:2]
        n_disp = max_disparity - min_disparity + 1
        if h * w * n_disp * self.bytes_per_cell(n_disp) > budget and tiling:
            from .tiling import match_tiled, plan_tiles

            try:  # tiles that fit instead of a refusal; none fits: the refusal below, with its options
                tiles = plan_tiles(self, (h, w), max_disparity, min_disparity, memory_budget=budget)
            except MemoryBudgetError:
                tiles = None
            if tiles is not None:
                return match_tiled(self, left, right, max_disparity, min_disparity, memory_budget=budget,
                                   dense=dense, bit_depth=bit_depth, value_range=value_range, tiles=tiles)
        _check_budget(h, w, n_disp, self.bytes_per_cell(n_disp), budget, "pipeline's volumes")
        original_left = left
        left, right = prepare_pair(left, right, bit_depth=bit_depth, value_range=value_range)  # one scale, both
        convert = COLOUR_SPACES[self.colour]
        left_c, right_c = convert(left), convert(right)
        cost = registry.costs[self.cost.method]
        params = self._stage_kwargs(self.cost, cost, "cost", budget)
        out_of_view = params.pop("out_of_view", None)
        volume = cost.load()(left_c, right_c, max_disparity, min_disparity, **params)
        left_f = left
        if self.aggregation.method != "none":
            aggregation = registry.aggregations[self.aggregation.method]
            volume = aggregation.load()(volume, left_f, right,
                                        **self._stage_kwargs(self.aggregation, aggregation, "aggregation", budget))
        if out_of_view is not None:  # after aggregation, which writes invalid_cost back; the volume is ours
            volume = neutral_out_of_view(volume, out_of_view, inplace=True)
        optimizer = registry.optimizers[self.optimizer.method]
        solution = optimizer.load()(volume, left_f,
                                    **self._stage_kwargs(self.optimizer, optimizer, "optimizer", budget))
        if solution.volume is None and self.refinement.subpixel != "none":
            # an optimizer without a volume of its own (scanline DP, graph cuts): the sub-pixel fit uses the
            # (aggregated) matching cost around its winners; validate() has refused the checks that need one
            from dataclasses import replace

            solution = replace(solution, volume=volume)
        if self.fuse is not None:  # the monocular prior replaces the hole filling
            from .refine.fill import fill_background
            from .refine.mono_fusion import check_fuse_settings, fuse_in_pipeline

            settings = check_fuse_settings(self.fuse)
            prior, space = registry.priors["mono"].load()(settings, original_left)
            fused = fuse_in_pipeline(settings, self.refinement.apply(solution, dense=False), original_left, prior,
                                     space, solution.volume)
            return fill_background(fused) if dense and np.isnan(fused).any() else fused
        return self.refinement.apply(solution, dense=dense)

    def _run_on_pair(self, optimizer, left, right, max_disparity, min_disparity, dense, budget,
                     progress=None) -> np.ndarray:
        """PatchMatch Stereo (preset slanted) tests continuous slanted planes on the prepared pair itself, with no
        cost volume; its post-processing is a refinement step (:mod:`stereodepth.refine.patchmatch_refinement`),
        and the fallback disparity a second pipeline's output, computed here when the stage names one."""
        from .optimize.patchmatch_stereo import REFINEMENT_PARAMS
        from .refine.patchmatch_refinement import check_refinement, refine_patchmatch

        params = self._stage_kwargs(self.optimizer, optimizer, "optimizer", budget)
        post = {name: params.pop(name) for name in REFINEMENT_PARAMS if name in params}
        fallback_preset = post.pop("fallback_preset", None)
        check_refinement(post.get("segment_scale"))
        _check_fallback_preset(fallback_preset)
        planes = optimizer.load()(None, left, right, max_disparity, min_disparity, progress=progress, **params)
        fallback = None
        if fallback_preset is not None and dense:
            fallback = match(left, right, max_disparity, min_disparity, preset=fallback_preset,
                             memory_budget=params.get("memory_budget"))
        return refine_patchmatch(planes, left, max_disparity, min_disparity, dense=dense, fallback=fallback,
                                 gamma=params.get("gamma", 10.0), **post)

    def _budget(self, memory_budget: int | None) -> int:
        from .cost.volume import DEFAULT_MEMORY_BUDGET

        if memory_budget is not None:
            if isinstance(memory_budget, bool) or not isinstance(memory_budget, (int, np.integer)) \
                    or memory_budget <= 0:
                raise InvalidInputError(f"memory_budget must be a positive number of bytes, got {memory_budget!r}")
            return int(memory_budget)
        configured = self.cost.params.get("memory_budget")
        return int(configured) if configured is not None else DEFAULT_MEMORY_BUDGET

    @staticmethod
    def _stage_kwargs(stage: Stage, method: registry.Method, name: str, budget: int) -> dict:
        # the stage's own parameters; a stage that checks its own arrays gets the pipeline's budget (which includes
        # [cost] memory_budget, a setting of the whole pipeline)
        kwargs = _kwargs(stage.params)
        kwargs.pop("memory_budget", None)
        if "memory_budget" in set(method.parameters(name)) - set(method.extra_params):
            kwargs["memory_budget"] = budget
        return kwargs

    def _run_downscaled(self, left, right, max_disparity, min_disparity, dense, bit_depth, value_range, budget,
                        tiling=True, progress=None):
        # Match the pair shrunk by f (area averaging) over the range divided by f, then bring the disparities back:
        # d = f * d_small, upsampled nearest-neighbour (holes stay holes, and a dense map differs from the sparse
        # one only in the holes).
        import cv2

        f = int(self.downscale)
        h, w = left.shape[:2]
        size = (max(1, w // f), max(1, h // f))
        lo, hi = int(np.floor(min_disparity / f)), int(np.ceil(max_disparity / f))
        try:
            validate_disparity_range(hi, lo, size[0])
        except InvalidInputError:
            # the small pair's bound, in the caller's full-resolution disparities: ceil(max / f) <= lo + w_small - 1
            raise InvalidInputError(
                f"with images.downscale = {f} the pair is matched at {size[0]} px wide, too narrow for the disparity "
                f"range [{min_disparity}, {max_disparity}]; use a max_disparity of at most "
                f"{f * (lo + size[0] - 1)} (and |min_disparity| below {f * size[0]}), or a smaller downscale"
            ) from None
        small_l = cv2.resize(left, size, interpolation=cv2.INTER_AREA)
        small_r = cv2.resize(right, size, interpolation=cv2.INTER_AREA)
        inner = copy.deepcopy(self)
        inner.downscale = 1
        disp = inner.run(small_l, small_r, hi, lo, dense=dense, bit_depth=bit_depth, value_range=value_range,
                         memory_budget=budget, tiling=tiling, progress=progress)
        up = cv2.resize(disp, (w, h), interpolation=cv2.INTER_NEAREST) * np.float32(f)
        return np.clip(up, min_disparity, max_disparity).astype(np.float32)

    def bytes_per_cell(self, n_disp: int = 64) -> float:
        """A conservative estimate of the peak bytes per (pixel, disparity) cell of the whole pipeline: the cost
        volume, the aggregation's working copies and the optimizer's, which live at the same time (each from its
        registry entry, :attr:`stereodepth.registry.Method.bytes_per_cell`; ``n_disp`` matters to methods that work
        in chunks of disparities)."""
        total = registry.costs[self.cost.method].cell_bytes(n_disp)
        if self.aggregation.method != "none":
            total += registry.aggregations[self.aggregation.method].cell_bytes(n_disp)
        return total + registry.optimizers[self.optimizer.method].cell_bytes(n_disp)

    # --- configuration -------------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        images = {"colour": self.colour, "downscale": self.downscale}
        images.update({k: v for k, v in (("bit_depth", self.bit_depth), ("value_range", self.value_range))
                       if v is not None})  # TOML has no null: unset means the dtype's default rule
        out = {"images": images, "cost": self.cost.to_dict(), "aggregation": self.aggregation.to_dict(),
               "optimizer": self.optimizer.to_dict(), "refinement": self.refinement.to_dict()}
        if self.fuse is not None:
            out["fuse"] = dict(self.fuse)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "Pipeline":
        default = cls()
        unknown = set(data) - {"images", "cost", "aggregation", "optimizer", "refinement", "fuse"}
        if unknown:
            raise ConfigError(f"unknown pipeline section(s) {', '.join(sorted(unknown))}; "
                              "expected images, cost, aggregation, optimizer, refinement, fuse")
        for section in ("images", "refinement", "fuse"):
            if not isinstance(data.get(section, {}), dict):
                raise ConfigError(f"[{section}] must be a table of settings, got {data[section]!r}")
        images = dict(data.get("images", {}))
        colour = images.pop("colour", default.colour)
        downscale = images.pop("downscale", default.downscale)
        bit_depth = images.pop("bit_depth", None)
        value_range = images.pop("value_range", None)
        if images:
            raise ConfigError(f"unknown [images] setting(s) {', '.join(sorted(images))}; "
                              "expected colour, downscale, bit_depth, value_range")
        Refinement = _refinement_class()
        ref_fields = {f.name for f in fields(Refinement)}
        ref = data.get("refinement", {})
        bad = set(ref) - ref_fields
        if bad:
            raise ConfigError(f"unknown refinement setting(s) {', '.join(sorted(bad))}; "
                              f"expected {', '.join(sorted(ref_fields))}")
        return cls(
            colour=str(colour),
            downscale=downscale,
            bit_depth=bit_depth,
            value_range=tuple(value_range) if isinstance(value_range, list) else value_range,
            cost=Stage.from_dict(data["cost"], "cost") if "cost" in data else default.cost,
            aggregation=Stage.from_dict(data["aggregation"], "aggregation") if "aggregation" in data
            else default.aggregation,
            optimizer=Stage.from_dict(data["optimizer"], "optimizer") if "optimizer" in data else default.optimizer,
            refinement=Refinement(**{**default.refinement.to_dict(), **ref}),
            fuse=dict(data["fuse"]) if "fuse" in data else None,
        )

    def to_toml(self) -> str:
        """The configuration as TOML text (:meth:`from_toml` reads it back to an equal pipeline)."""
        import tomli_w

        try:
            return tomli_w.dumps(_plain(self.to_dict()))
        except TypeError as exc:
            raise ConfigError(f"cannot write the configuration to TOML: {exc}") from None

    @classmethod
    def from_toml(cls, path_or_text: str | os.PathLike) -> "Pipeline":
        """Read a configuration from a TOML file path (or from TOML text if it is not an existing path)."""
        text = str(path_or_text)
        looks_like_path = isinstance(path_or_text, os.PathLike) or (
            "\n" not in text and "=" not in text and (os.sep in text or os.path.splitext(text)[1] != ""))
        if looks_like_path and not os.path.exists(text):
            raise FileFormatError(f"config file not found: {text}")
        if os.path.exists(text):
            try:
                with open(text, "rb") as fh:
                    data = tomllib.load(fh)
            except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
                raise FileFormatError(f"{text}: not valid TOML: {exc}") from None
        else:
            try:
                data = tomllib.loads(text)
            except tomllib.TOMLDecodeError as exc:
                raise ConfigError(f"not valid TOML: {exc}") from None
        return cls.from_dict(data)

    @classmethod
    def preset(cls, name: PresetName | str) -> "Pipeline":
        """A new pipeline from a registered preset (:data:`stereodepth.registry.presets`, e.g. ``"default"``)."""
        return cls.from_dict(copy.deepcopy(dict(registry.presets.get_method(name).config)))

    def with_methods(self, *, cost: str | None = None, aggregation: str | None = None,
                     optimizer: str | None = None) -> "Pipeline":
        """A copy with stages swapped for other registered methods, as ``stereodepth match --cost X`` does.

        A swapped stage takes its registry entry's ``defaults``. A swapped cost keeps the pipeline's
        ``out_of_view`` and ``memory_budget`` (pipeline settings) and brings the optimizer parameters tuned for it
        (its entry's ``optimizer_defaults``, e.g. SGM's P1 and P2 in the cost's units), which replace the old
        cost's. An optimizer that returns no cost volume (``dp``) switches off the left-right check and the
        uniqueness ratio, which need one.
        """
        pipe = copy.deepcopy(self)
        if cost is not None:
            entry = registry.costs.get_method(cost)
            kept = {k: v for k, v in pipe.cost.params.items() if k in ("out_of_view", "memory_budget")}
            pipe.cost = Stage(cost, {**copy.deepcopy(dict(entry.defaults)), **kept})
        if aggregation is not None:
            entry = registry.aggregations.get_method(aggregation, allow_none=True) if aggregation != "none" else None
            pipe.aggregation = Stage(aggregation, copy.deepcopy(dict(entry.defaults)) if entry else {})
        if optimizer is not None:
            entry = registry.optimizers.get_method(optimizer)
            pipe.optimizer = Stage(optimizer, copy.deepcopy(dict(entry.defaults)))
            if not entry.returns_volume:
                pipe.refinement.left_right_check = False
                pipe.refinement.uniqueness_ratio = 0.0
        if cost is not None or optimizer is not None:
            tuned = registry.costs[pipe.cost.method].optimizer_defaults.get(pipe.optimizer.method, {})
            pipe.optimizer.params.update(copy.deepcopy(dict(tuned)))
        pipe.validate()
        return pipe


def _check_budget(h: int, w: int, n_disp: int, bytes_per_cell: float, budget: int, what: str) -> None:
    from .cost.volume import check_budget

    check_budget(h, w, n_disp, bytes_per_cell, 1.0, budget, what,
                 budget_hint="memory_budget= of match() or Pipeline.run(), --memory-budget on the command line")


def _kwargs(params: dict) -> dict:
    # TOML has no tuples: lists of ints (windows) go to the functions as tuples
    return {k: tuple(v) if isinstance(v, list) else v for k, v in params.items()}


def _plain(value):
    # NumPy scalars and tuples as the TOML writer's Python types
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


#: The presets. ``default``: census 9x7 + 8-path SGM (edge-aware P2) + full refinement; ``fast``: the same with
#: 4 paths on the pair downscaled by 2; ``accurate``: census plus a truncated gradient term. All three give the
#: left band's out-of-image disparities a neutral cost (``out_of_view``, see cost.out_of_view). The penalties and
#: that factor were chosen on the 15 MiddEval3 quarter-size training scenes (benchmarks/RESULTS.md). Each preset is
#: written out whole, not as overrides of another, so that it reads in one place and a change to one leaves the
#: others as they were tuned.
_PRESETS: dict[str, dict] = {
    "fast": {
        "images": {"colour": "gray", "downscale": 2},
        "cost": {"method": "census", "window": [9, 7], "out_of_view": 0.75},
        "aggregation": {"method": "none"},
        "optimizer": {"method": "sgm", "paths": 4, "p1": 4, "p2": 60, "p2_mode": "edge"},
        "refinement": {"subpixel": "parabola", "uniqueness_ratio": 0.0, "left_right_check": True,
                       "median_size": 5, "speckle_size": 100, "fill": "background"},
    },
    "default": {
        "images": {"colour": "gray"},
        "cost": {"method": "census", "window": [9, 7], "out_of_view": 0.75},
        "aggregation": {"method": "none"},
        "optimizer": {"method": "sgm", "paths": 8, "p1": 4, "p2": 60, "p2_mode": "edge"},
        "refinement": {"subpixel": "parabola", "uniqueness_ratio": 0.0, "left_right_check": True,
                       "median_size": 5, "speckle_size": 100, "fill": "occlusion-aware"},
    },
    "accurate": {
        "images": {"colour": "gray"},
        "cost": {"method": "census_gradient", "window": [9, 7], "gradient_weight": 0.4, "truncation": 15.0,
                 "out_of_view": 0.75},
        "aggregation": {"method": "none"},
        "optimizer": {"method": "sgm", "paths": 8, "p1": 5, "p2": 70, "p2_mode": "edge"},
        "refinement": {"subpixel": "parabola", "uniqueness_ratio": 0.0, "left_right_check": True,
                       "median_size": 5, "speckle_size": 100, "fill": "occlusion-aware"},
    },
}

# MC-CNN (the [learned] extra): the paper's post-processing with our stages: cross-based aggregation, SGM with the
# edge rule, left-right check, sub-pixel, 5x5 median and, last, the bilateral filter (Zbontar & LeCun, JMLR 2016).
# Penalties are in the costs' own units (1 - similarity), chosen for mccnn_fast on 3 MiddEval3-Q scenes of mccnn's
# training set (benchmarks/learned.py) and halved for the accurate net, whose costs span [0, 1] instead of [0, 2].
# The bilateral filter has the paper's Middlebury settings (sigma 1.67 px accurate, 6 px fast; threshold 2 px).
_MCCNN_REFINEMENT = {"subpixel": "parabola", "uniqueness_ratio": 0.0, "left_right_check": True, "median_size": 5,
                     "speckle_size": 100, "fill": "occlusion-aware", "bilateral_threshold": 2.0}
_PRESETS["mccnn"] = {
    "images": {"colour": "gray"},
    "cost": {"method": "mccnn_accurate", "out_of_view": 0.75},
    "aggregation": {"method": "cross_based", "tau": 5.0, "max_arm": 14, "iterations": 2},
    "optimizer": {"method": "sgm", "paths": 8, "p1": 0.05, "p2": 1.0, "p2_mode": "edge"},
    "refinement": {**_MCCNN_REFINEMENT, "bilateral_sigma": 1.67}}
_PRESETS["mccnn_fast"] = {
    "images": {"colour": "gray"},
    "cost": {"method": "mccnn_fast", "out_of_view": 0.75},
    "aggregation": {"method": "cross_based", "tau": 5.0, "max_arm": 14, "iterations": 2},
    "optimizer": {"method": "sgm", "paths": 8, "p1": 0.1, "p2": 2.0, "p2_mode": "edge"},
    "refinement": {**_MCCNN_REFINEMENT, "bilateral_sigma": 6.0}}

# PatchMatch Stereo (optimize.patchmatch_stereo) works on the pair, not on a volume: the cost stage below is not
# run, and the refinement chain's steps are off (its own left-right check, plane fill and weighted median run in
# refine.patchmatch_refinement). Its left-right failures take the accurate preset's checked SGM disparity where that has one, then the
# segment planes. Settings from benchmarks/slanted.py on the 15 MiddEval3-Q scenes (benchmarks/RESULTS.md). Coarse
# to fine (issue 25): the 3 iterations run at quarter size (radius 4, stride 1), then 1 iteration at half and at full
# size from the planes carried up, refined from 1/4 of the first step: 2x fewer CPU s, 12.95 % (was 12.89) with
# ndisp - 1, 12.83 % (was 13.19) with ndisp; levels=1 is the single-scale schedule.
_PRESETS["slanted"] = {
    "images": {"colour": "rgb"},
    "cost": {"method": "census", "window": [9, 7]},
    "aggregation": {"method": "none"},
    "optimizer": {"method": "patchmatch", "radius": 14, "stride": 2, "iterations": 3, "levels": 3,
                  "fine_iterations": 1, "fine_refine": 0.25, "ad_weight": 0.0,
                  "census_weight": 1.0, "gamma": 20.0, "left_right_max_diff": 0.15, "segment_scale": 60.0,
                  "median_radius": 8, "fallback_preset": "accurate"},
    "refinement": {"subpixel": "none", "uniqueness_ratio": 0.0, "left_right_check": False, "median_size": 0,
                   "speckle_size": 0, "fill": "background"}}

_DESCRIPTIONS = {"fast": "census + 4-path SGM on the pair downscaled by 2",
                 "default": "census 9x7 + 8-path SGM (edge-aware P2) + full refinement",
                 "accurate": "census + truncated gradient + 8-path SGM + full refinement",
                 "mccnn": "MC-CNN-accurate + cross-based aggregation + SGM + refinement (needs [learned])",
                 "mccnn_fast": "MC-CNN-fast + cross-based aggregation + SGM + refinement (needs [learned])",
                 "slanted": "PatchMatch Stereo, coarse to fine: slanted planes (29x29 window), census, strict LR check; "
                             "failures from accurate's checked SGM, then segment planes"}
for _name, _config in _PRESETS.items():
    registry.presets.register(Preset(_name, _config, _DESCRIPTIONS[_name]))
del _name, _config

#: name -> preset configuration: a read-only view of :data:`stereodepth.registry.presets` (each lookup a copy).
PRESETS = registry.presets.configs()


def _check_fallback_preset(name: str | None) -> None:
    # refused before PatchMatch runs: an unknown preset, or one that would call PatchMatch again
    if name is None:
        return
    if not isinstance(name, str) or name not in registry.presets:
        raise InvalidInputError(f"patchmatch fallback_preset must be a preset name ({', '.join(registry.presets)}) "
                                f"or None, got {name!r}")
    if registry.presets[name].config.get("optimizer", {}).get("method") == "patchmatch":
        raise InvalidInputError(f"patchmatch fallback_preset {name!r} runs PatchMatch itself; pick a preset "
                                f"that matches on a cost volume, e.g. 'accurate'")


def match(left: np.ndarray, right: np.ndarray, max_disparity: int, min_disparity: int = 0, *,
          preset: PresetName | str = "default", dense: bool = False, bit_depth: int | None = None,
          value_range: tuple[float, float] | None = None, memory_budget: int | None = None,
          tiling: bool = True) -> np.ndarray:
    """Disparity map of a rectified pair with one of the presets: float32 (H, W), NaN where invalid.

    Left is the reference: pixel (x, y) of ``left`` matches (x - d, y) of ``right``.

    Parameters:
        left, right: the rectified pair (uint8, uint16 or float; gray or colour).
        max_disparity, min_disparity: the inclusive integer disparity range searched (px); min default 0.
        preset: a registered preset (``"fast"``, ``"default"``, ``"accurate"`` or a plugin's). Default "default".
        dense: fill the holes (background-favouring, as the KITTI devkit interpolates) so every pixel has a value.
        bit_depth, value_range: the intensity scale (see :meth:`Pipeline.run` and :mod:`stereodepth.images`).
        memory_budget: bytes the pipeline's volumes may take (default 4 GiB); checked before allocating.
        tiling: past the budget, match in overlapping tiles (True, the default) or refuse (False); see
            :meth:`Pipeline.run`.
    """
    return Pipeline.preset(preset).run(left, right, max_disparity, min_disparity, dense=dense, bit_depth=bit_depth,
                                       value_range=value_range, memory_budget=memory_budget, tiling=tiling)
