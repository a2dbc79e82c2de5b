"""Simulated logs with ground truth: routes, driving, odometry, laser, people, landmarks.

``mcl.sim.simulate.simulate`` assembles a course log from the parts (``routes``, ``drive``,
``odometry``, ``laser``, ``obstacles``); ``mcl.sim.profiles`` names robots unlike the Wean one
(lidar geometry and mount, odometry topics, stationary start, map cell size) that drive the
map resampled by ``mcl.sim.world``; ``mcl.sim.landmarks`` simulates the range-to-landmarks
scenario. Every random number comes from the caller's ``np.random.Generator``.
"""
