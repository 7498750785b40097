"""Refinement: sub-pixel fits, left-right and uniqueness checks, median, speckle and bilateral filters, hole filling.

The hole fillers are registered in :data:`stereodepth.registry.fillers` (below) and imported on first use; the
functions are re-exported lazily, so importing this package imports no kernel.
"""

from __future__ import annotations

from importlib import import_module

from ..registry import Method, fillers

for _method in (
    Method("occlusion-aware", "stereodepth.refine.interpolate:fill_occlusion_aware", 0.0,
           description="occluded holes take the background, mismatches the median of their surroundings"),
    Method("background", "stereodepth.refine.fill:fill_background", 0.0,
           description="the lower of the nearest valid disparities left and right (KITTI devkit)"),
    Method("nearest", "stereodepth.refine.fill:fill_nearest", 0.0, description="the nearest valid disparity"),
):
    fillers.register(_method)
del _method

#: name -> hole filler (read-only view of :data:`stereodepth.registry.fillers`), used when a dense map is asked for.
FILLERS = fillers.functions()

# Names re-exported lazily (PEP 562): none of them is also a submodule's name.
_LAZY = {
    "left_right_check": "consistency", "uniqueness_mask": "consistency",
    "fill_background": "fill", "fill_nearest": "fill",
    "fill_occlusion_aware": "interpolate", "occlusion_mask": "interpolate",
    "median_filter": "median", "remove_speckles": "speckle", "bilateral_disparity_filter": "bilateral",
    "refine_subpixel": "subpixel", "subpixel_offsets": "subpixel",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["FILLERS", *_LAZY]
