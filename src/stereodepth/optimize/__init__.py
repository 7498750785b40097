"""Optimization: functions ``optimize(volume, left, **params) -> Solution``.

``left`` is the reference image as float32 (gray or colour), used by edge-sensitive smoothness terms. Each optimizer
is registered once in :data:`stereodepth.registry.optimizers` (below) with its bytes per cell and whether its
Solution carries a cost volume; it is imported on first use. Import a function from its module
(``from stereodepth.optimize.sgm import semi_global_matching``).
"""

from __future__ import annotations

from importlib import import_module

from ..registry import Method, optimizers

# bytes_per_cell: the working arrays each optimizer holds per (pixel, disparity) cell besides its input volume
# (its own check_budget: SGM int16 path sums x 2.5, BP float32 messages x 7.5, graph cuts' float64 data term, the
# simple tree's 6 float32 volumes; WTA and scanline DP only hold (H, W) or per-row arrays).
for _method in (
    Method("wta", "stereodepth.optimize.wta:winner_take_all", 0.0, description="winner-take-all"),
    Method("sgm", "stereodepth.optimize.sgm:semi_global_matching", 5.0,
           description="semi-global matching (Hirschmueller 2008)"),
    Method("dp", "stereodepth.optimize.scanline_dp:scanline_dp", 0.0, returns_volume=False,
           description="scanline dynamic programming with occlusions"),
    Method("bp", "stereodepth.optimize.belief_propagation:belief_propagation", 30.0,
           description="hierarchical loopy belief propagation (Felzenszwalb & Huttenlocher 2006)"),
    Method("expansion", "stereodepth.optimize.graph_cuts:alpha_expansion", 8.0, returns_volume=False,
           description="graph cuts, alpha-expansion (Boykov et al. 2001)"),
    Method("swap", "stereodepth.optimize.graph_cuts:alpha_beta_swap", 8.0, returns_volume=False,
           description="graph cuts, alpha-beta swap (Boykov et al. 2001)"),
    Method("tree", "stereodepth.optimize.simple_tree:simple_tree", 32.0, description="simple tree (Bleyer 2008)"),
    # takes the pair, not a volume (Pipeline.run skips the cost stage for it) and gives both views' planes; the
    # refinement step refine.patchmatch_refinement checks and fills them (the last four params are its)
    Method("patchmatch", "stereodepth.optimize.patchmatch_stereo:patchmatch_optimizer", 0.0, returns_volume=False,
           params=("radius", "stride", "iterations", "gamma", "alpha", "tau_colour", "tau_gradient", "max_slope",
                   "ad_weight", "census_weight", "census_window", "refine_decay", "coarse_iterations", "levels",
                   "fine_iterations", "fine_refine", "fine_dz", "fine_min_dz", "fine_subsample", "full_stride", "seed",
                   "left_right_max_diff",
                   "median_radius",
                   "segment_scale", "fallback_preset", "memory_budget"),
           description="PatchMatch Stereo, slanted planes on the pair (Bleyer, Rhemann & Rother 2011)"),
):
    optimizers.register(_method)
del _method

#: name -> optimizer (read-only view of :data:`stereodepth.registry.optimizers`, each imported on lookup).
OPTIMIZERS = optimizers.functions()

# Names re-exported lazily (PEP 562): none of them is also a submodule's name.
_LAZY = {"Solution": "solution", "winner_take_all": "wta", "semi_global_matching": "sgm",
         "alpha_expansion": "graph_cuts",
         "alpha_beta_swap": "graph_cuts"}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["OPTIMIZERS", *_LAZY]
