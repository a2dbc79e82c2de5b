"""ROS 2 message definitions (``ros2msg`` text, dependencies included) for the MCAP schemas.

The text follows rosbag2's MCAP convention: the top-level definition, then each dependency
after a line of 80 ``=`` and a ``MSG: pkg/Type`` line. Field lists match ROS 2 Humble.
"""

from __future__ import annotations

_SEP = "=" * 80

_DEFS: dict[str, str] = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Pose": "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    "geometry_msgs/PoseWithCovariance": "geometry_msgs/Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/PoseWithCovarianceStamped": (
        "std_msgs/Header header\ngeometry_msgs/PoseWithCovariance pose\n"
    ),
    "geometry_msgs/PoseArray": "std_msgs/Header header\ngeometry_msgs/Pose[] poses\n",
    "geometry_msgs/Twist": "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    "geometry_msgs/TwistWithCovariance": "geometry_msgs/Twist twist\nfloat64[36] covariance\n",
    "geometry_msgs/Transform": (
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
    ),
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"
    ),
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms\n",
    "sensor_msgs/LaserScan": (
        "std_msgs/Header header\n"
        "float32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\n"
        "float32 time_increment\nfloat32 scan_time\n"
        "float32 range_min\nfloat32 range_max\n"
        "float32[] ranges\nfloat32[] intensities\n"
    ),
    "nav_msgs/Odometry": (
        "std_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n"
    ),
    "nav_msgs/MapMetaData": (
        "builtin_interfaces/Time map_load_time\nfloat32 resolution\n"
        "uint32 width\nuint32 height\ngeometry_msgs/Pose origin\n"
    ),
    "nav_msgs/OccupancyGrid": "std_msgs/Header header\nnav_msgs/MapMetaData info\nint8[] data\n",
}

LASER_SCAN = "sensor_msgs/msg/LaserScan"
ODOMETRY = "nav_msgs/msg/Odometry"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"


def _short(name: str) -> str:
    """Return ``pkg/Type`` for ``pkg/msg/Type``."""
    pkg, _, typ = name.split("/")
    return f"{pkg}/{typ}"


def _dependencies(short_name: str, seen: list[str]) -> None:
    """Append the dependencies of ``short_name`` (depth first, each once) to ``seen``."""
    for line in _DEFS[short_name].splitlines():
        typ = line.split()[0].split("[")[0]
        if "/" in typ and typ not in seen:
            seen.append(typ)
            _dependencies(typ, seen)


def msgdef_text(schema_name: str) -> str:
    """Return the full ``ros2msg`` definition text of ``schema_name`` (``pkg/msg/Type``)."""
    short = _short(schema_name)
    deps: list[str] = []
    _dependencies(short, deps)
    parts = [_DEFS[short]]
    parts += [f"{_SEP}\nMSG: {dep}\n{_DEFS[dep]}" for dep in deps]
    return "".join(parts)
