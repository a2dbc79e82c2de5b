"""Ray casting on occupancy grids: exact traversal, Bresenham, distance marching, lookup table.

- :mod:`~mcl.raycast.ray_map`: the prepared map arrays (``RayMap``, distance field).
- :mod:`~mcl.raycast.distance`: the exact Euclidean distance transform (Felzenszwalb &
  Huttenlocher 2012).
- :mod:`~mcl.raycast.exact`, :mod:`~mcl.raycast.bresenham`, :mod:`~mcl.raycast.marching`,
  :mod:`~mcl.raycast.table`: the casters, each a scalar and a parallel ``*_many`` kernel.
- :mod:`~mcl.raycast.prefetch`: cache prefetch hints for the table lookups.
- :mod:`~mcl.raycast.registry`: ``RAY_CASTERS`` by name and ``make_caster``.
"""
