"""I/O adapters: course logs and maps, ROS map_server maps, ROS 2 MCAP (read and write)."""
