"""The results MCAP's message encoders (checked against mcap_ros2's decoders)."""

from __future__ import annotations

import numpy as np

from converters.results_mcap import (
    encode_pose_array,
    encode_pose_with_covariance_stamped,
    msgdef_text,
    planar_covariance_6x6,
)


def test_encoders_match_mcap_ros2() -> None:
    from mcap_ros2._dynamic import generate_dynamic

    for name, data, check in [
        (
            "geometry_msgs/msg/PoseWithCovarianceStamped",
            encode_pose_with_covariance_stamped(
                5_000_000_123, "map", (1.0, -2.0, 0.3), np.arange(9.0).reshape(3, 3)
            ),
            lambda m: (m.pose.pose.position.y, m.pose.covariance[35], m.header.stamp.nanosec),
        ),
        (
            "geometry_msgs/msg/PoseArray",
            encode_pose_array(7, "map", np.array([1.0, 2.0]), np.array([3.0, 4.0]), np.zeros(2)),
            lambda m: (len(m.poses), m.poses[1].position.y, m.poses[1].orientation.w),
        ),
        (
            "geometry_msgs/msg/PoseArray",
            encode_pose_array(7, "map", np.zeros(0), np.zeros(0), np.zeros(0)),
            lambda m: (len(m.poses), m.header.frame_id),
        ),
    ]:
        decoders = generate_dynamic(name, msgdef_text(name))  # type: ignore[no-untyped-call]
        msg = decoders[name](data)
        got = check(msg)
        if name.endswith("Stamped"):
            assert got == (-2.0, 8.0, 123)
        elif got[0] == 2:
            assert got == (2, 4.0, 1.0)
        else:
            assert got == (0, "map")
    cov = planar_covariance_6x6(np.arange(9.0).reshape(3, 3)).reshape(6, 6)
    assert cov[0, 5] == 2.0 and cov[5, 0] == 6.0 and cov[2, 2] == 0.0
