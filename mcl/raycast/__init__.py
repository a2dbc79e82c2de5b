"""Ray casting on occupancy grids: exact traversal, Bresenham, distance marching, lookup table.

- :mod:`~mcl.raycast.ray_map`: the prepared map arrays (``RayMap``, distance field).
- :mod:`~mcl.raycast.distance`: the exact Euclidean distance transform (Felzenszwalb &
  Huttenlocher 2012).
- :mod:`~mcl.raycast.exact`, :mod:`~mcl.raycast.bresenham`, :mod:`~mcl.raycast.marching`,
  :mod:`~mcl.raycast.table`: the casters, each a scalar and a parallel ``*_many`` kernel.
- :mod:`~mcl.raycast.prefetch`: cache prefetch hints for the table lookups.
- :mod:`~mcl.raycast.registry`: ``RAY_CASTERS`` by name and ``make_caster``.
"""

# TRANSITIONAL SHIM: the names of the former flat module ``mcl/raycast.py``.
from mcl.raycast.bresenham import cast_bresenham as cast_bresenham
from mcl.raycast.bresenham import cast_bresenham_many as cast_bresenham_many
from mcl.raycast.exact import cast_exact as cast_exact
from mcl.raycast.exact import cast_exact_many as cast_exact_many
from mcl.raycast.marching import cast_marching as cast_marching
from mcl.raycast.marching import cast_marching_many as cast_marching_many
from mcl.raycast.prefetch import prefetch as prefetch
from mcl.raycast.prefetch import prefetch_bins as prefetch_bins
from mcl.raycast.ray_map import RayMap as RayMap
from mcl.raycast.ray_map import prepare_distance_map as prepare_distance_map
from mcl.raycast.ray_map import prepare_ray_map as prepare_ray_map
from mcl.raycast.registry import CASTER_NAMES as CASTER_NAMES
from mcl.raycast.registry import RAY_CASTERS as RAY_CASTERS
from mcl.raycast.registry import PreparedCaster as PreparedCaster
from mcl.raycast.registry import RayCaster as RayCaster
from mcl.raycast.registry import make_caster as make_caster
from mcl.raycast.table import RangeTable as RangeTable
from mcl.raycast.table import build_range_table as build_range_table
from mcl.raycast.table import cast_table_many as cast_table_many
from mcl.raycast.table import table_range_m as table_range_m
