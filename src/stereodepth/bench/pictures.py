"""The report's pictures of one scene and method beyond the thumbnails: the paper figure (left image, disparity
with its colour bar, error map with its colour bar and bad rate; :mod:`stereodepth.viz.figure`) and the 3D viewer
page of the cloud (:mod:`stereodepth.viewer`, decimated to :data:`VIEW_BUDGET` points), which ``index.html``
embeds in an ``<iframe>``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..viz.figure import match_figure, write_figure

#: points per scene in the report's viewer: enough to see the surface, small enough for software WebGL and for
#: a report of many scenes (each page carries three.js, ~0.7 MB, and its points, ~16 bytes each in base64).
VIEW_BUDGET = 60_000
FIGURE_WIDTH = 320


def write_scene_figure(path: Path, sample, disparity: np.ndarray, vmin: float, vmax: float,
                       threshold: float) -> Path:
    """The paper figure of ``disparity`` on ``sample`` (its GT for the error map) at ``path``."""
    gt = np.asarray(sample.gt, np.float32)
    return write_figure(path, match_figure(sample.left, disparity, gt, vmin=vmin, vmax=vmax, threshold=threshold,
                                           panel_width=FIGURE_WIDTH))


def scene_view(sample, disparity: np.ndarray, title: str) -> str | None:
    """The viewer page (HTML) of the cloud of ``disparity`` (the sample's calibration, the left image's colours);
    None when the scene has no calibration or no valid pixel."""
    if sample.calib is None or not np.isfinite(disparity).any():
        return None
    from ..depth import disparity_to_points
    from ..viewer.items import cloud_item
    from ..viewer.page import view_page

    points, colours = disparity_to_points(disparity, sample.calib, image=sample.left)
    if len(points) == 0:
        return None
    return view_page([cloud_item(f"{title} cloud", points, colours, VIEW_BUDGET)], title)
