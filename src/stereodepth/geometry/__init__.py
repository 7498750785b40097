"""Geometry: camera model, epipolar geometry, calibration, rectification (calibrated, uncalibrated, polar), triangulation,
normal maps.

Takes a user from raw images to rectified pairs with a Middlebury-style calib.txt, and from disparities to metric
3-D points. Convention: a left pixel x₁ and its right match x₂ satisfy x₂ᵀ F x₁ = 0; the right camera sees a left
camera point X₁ at X₂ = R X₁ + T.
"""

from .calibrate import Calibration, ViewResult, calibrate_stereo, find_corners
from .calibfile import rectified_calib, write_rectified_calib
from .camera import Camera, homography_map, undistort_rectify_map
from .draw import draw_epipolar_lines, draw_rectified_rows
from .epipolar import epipolar_distances, epipolar_lines, epipoles
from .essential import (decompose_essential, essential_from_fundamental, essential_from_pose,
                        fundamental_from_essential, fundamental_from_pose, recover_pose)
from .features import match_features
from .fundamental import eight_point, sampson_distance, seven_point
from .fundamental_quasi_euclidean import QuasiEuclideanFit, quasi_euclidean_fundamental
from .rectification import Rectification, ViewWarp
from .rectification_metrics import Distortion, VerticalError, distortion, vertical_error
from .rectify import RectifiedPair, rectify_pair
from .rectify_calibrated import bouguet, fusiello
from .rectify_polar import PolarRectification, epipole_inside, load_polar, polar, save_polar
from .rectify_uncalibrated import hartley, loop_zhang
from .rig import StereoRig, load_rig, read_kitti_rig, save_rig
from .robust import FundamentalEstimate, estimate_fundamental
from .triangulate import (disparity_to_points_rectified, rectified_projections, triangulate_dlt,
                          triangulate_midpoint)

__all__ = [
    "Camera", "homography_map", "undistort_rectify_map",
    "eight_point", "seven_point", "sampson_distance", "estimate_fundamental", "FundamentalEstimate",
    "epipolar_lines", "epipoles", "epipolar_distances",
    "essential_from_pose", "essential_from_fundamental", "fundamental_from_essential", "fundamental_from_pose",
    "decompose_essential", "recover_pose",
    "match_features",
    "StereoRig", "save_rig", "load_rig", "read_kitti_rig",
    "calibrate_stereo", "find_corners", "Calibration", "ViewResult",
    "Rectification", "ViewWarp", "fusiello", "bouguet", "hartley", "loop_zhang", "rectify_pair", "RectifiedPair",
    "polar", "PolarRectification", "epipole_inside", "save_polar", "load_polar",
    "quasi_euclidean_fundamental", "QuasiEuclideanFit",
    "vertical_error", "distortion", "VerticalError", "Distortion",
    "rectified_calib", "write_rectified_calib",
    "triangulate_dlt", "triangulate_midpoint", "rectified_projections", "disparity_to_points_rectified",
    "draw_epipolar_lines", "draw_rectified_rows",
]
