"""Laser sensor models behind one protocol (:class:`~mcl.sensors.protocol.SensorModel`).

- :mod:`~mcl.sensors.beam`: the beam model's density, table and kernels (Thrun Table 6.1).
- :mod:`~mcl.sensors.beam_model`: the beam model bound to a map and a ray caster.
- :mod:`~mcl.sensors.likelihood_field`: the likelihood-field model (Thrun Table 6.3).
- :mod:`~mcl.sensors.end_point`: beam end points against the obstacles (diagnostics).
- :mod:`~mcl.sensors.scan_geometry`: the beam layout of a scan.
"""
