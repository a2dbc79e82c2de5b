"""Localization from ranges (and optional bearings) to known landmarks, on the shared filter.

- :mod:`~mcl.landmarks.map`: the known landmarks and the measurement stream.
- :mod:`~mcl.landmarks.filter`: settings, the filter with roughening, and its run.
- The measurement model is :mod:`mcl.sensors.landmark` (Thrun Table 6.4).
"""
