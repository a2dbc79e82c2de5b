"""``mcl calibrate``: learn a log's beam model and odometry noise, write a config for ``mcl run``.

Steps (Probabilistic Robotics, Thrun, Burgard, Fox 2005):

1. A trajectory: a TUM file matched to the scans by time (``--trajectory``), or the estimate
   of ``mcl run`` with the base configuration (no recording), tried with ``tries`` seeds until
   one localizes; then only the scans on which that run was converged are used (all of them
   from its first convergence on, except during a dip of the convergence test).
2. Expected ranges z*: the exact ray caster (Amanatides & Woo 1987) from the laser pose of
   every used scan (the robot pose composed with the log's laser offset, 0.25 m forward on
   the Wean robot), for every ``beam_step``-th beam, capped at the log's range_max.
3. EM for the beam model's intrinsic parameters (Table 6.2,
   ``mcl.calibration.beam_em.fit_beam_model``) from the base configuration's values, and maximum
   likelihood of the odometry alphas (Table 5.6,
   ``mcl.calibration.motion_alphas.fit_motion_alphas``) over the filter's update segments.
4. The base configuration with the learned ``[beam]`` and ``[motion]`` values, written in full
   with ``pipeline.config.render_config`` (``mcl run --config`` reads it), plus optional PNG
   plots (``pipeline.calibrate.plots``) and a Rerun recording (``recordings.calibration``).

Modules: ``readings`` (trajectory, laser poses, expected ranges), ``fit`` (EM and the alphas),
``report`` (tables and texts), ``plots`` (PNG), ``command`` (the whole ``mcl calibrate``).
"""
