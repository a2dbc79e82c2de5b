# TRANSITIONAL SHIM
from mcl.raycast.distance import distance_transform_m as distance_transform_m
from mcl.raycast.distance import signed_distance_m as signed_distance_m
from mcl.raycast.distance import (
    squared_distance_transform_cells as squared_distance_transform_cells,
)
