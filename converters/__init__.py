"""I/O adapters: course logs and maps, ROS map_server maps, ROS 2 MCAP (read and write).

The lowest I/O layer: ``converters.atomic`` (atomic file writes) and ``converters.errors``
(``InputError``, printed by the CLI as one line) are shared by ``recordings`` and ``pipeline``.
"""
