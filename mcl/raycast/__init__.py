"""Ray casting on occupancy grids: exact traversal, Bresenham, marching, lookup tables, CDDT.

- :mod:`~mcl.raycast.ray_map`: the prepared map arrays (``RayMap``, distance field).
- :mod:`~mcl.raycast.distance`: the exact Euclidean distance transform (Felzenszwalb &
  Huttenlocher 2012).
- :mod:`~mcl.raycast.exact`, :mod:`~mcl.raycast.bresenham`, :mod:`~mcl.raycast.marching`,
  :mod:`~mcl.raycast.table`: the casters, each a scalar and a parallel ``*_many`` kernel.
- :mod:`~mcl.raycast.cddt`: the compressed directional distance transform and its pruned
  form (Walsh & Karaman 2018), for maps whose range table would not fit in memory.
- :mod:`~mcl.raycast.coarse_table`, :mod:`~mcl.raycast.coarse_neighbours`: a range table
  at one sample point per block of cells, read at the sample nearest each beam's line.
- :mod:`~mcl.raycast.prefetch`: cache prefetch hints for the table lookups.
- :mod:`~mcl.raycast.registry`: ``RAY_CASTERS`` by name, ``make_caster`` and the "auto"
  choice within a memory budget (``choose_caster``).
"""
