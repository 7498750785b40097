"""Matching costs: functions ``cost(left, right, max_disparity, min_disparity=0, **params) -> CostVolume``."""

from .ad_census import ad_census
from .census import census
from .census_gradient import census_gradient
from .gradient import colour_gradient, gradient
from .mutual_information import mutual_information
from .out_of_view import neutral_out_of_view
from .rank import rank
from .pixelwise import absolute_difference, birchfield_tomasi, squared_difference, truncated_absolute_difference
from .window import sum_of_absolute_differences, sum_of_squared_differences, zncc
from .volume import CostVolume, check_budget, valid_match_mask

#: name -> cost function, as the Pipeline and the CLI know them.
COSTS = {
    "ad": absolute_difference,
    "sd": squared_difference,
    "tad": truncated_absolute_difference,
    "bt": birchfield_tomasi,
    "sad": sum_of_absolute_differences,
    "ssd": sum_of_squared_differences,
    "zncc": zncc,
    "census": census,
    "census_gradient": census_gradient,
    "rank": rank,
    "gradient": gradient,
    "colour_gradient": colour_gradient,
    "ad_census": ad_census,
    "mi": mutual_information,
}

__all__ = ["COSTS", "CostVolume", "absolute_difference", "ad_census", "birchfield_tomasi", "census", "census_gradient", "check_budget",
           "colour_gradient", "gradient", "mutual_information", "neutral_out_of_view", "rank",
           "squared_difference", "sum_of_absolute_differences", "sum_of_squared_differences",
           "truncated_absolute_difference", "valid_match_mask", "zncc"]
