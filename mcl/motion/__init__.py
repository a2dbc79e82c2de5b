"""Motion models: how a control moves the particles (Thrun et al. 2005, chapter 5)."""

# TRANSITIONAL SHIM
from mcl.geometry import compose_delta as compose_delta
from mcl.geometry import odometry_delta as odometry_delta
from mcl.geometry import wrap_angle as wrap_angle
from mcl.motion.odometry import OdometryMotionParams as OdometryMotionParams
from mcl.motion.odometry import _min_turn as _min_turn
from mcl.motion.odometry import sample_odometry_motion as sample_odometry_motion
