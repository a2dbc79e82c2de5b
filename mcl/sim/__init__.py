"""Simulated logs with ground truth: routes, driving, odometry, laser, people, landmarks.

``mcl.sim.simulate.simulate`` assembles a course log from the parts (``routes``, ``drive``,
``odometry``, ``laser``, ``obstacles``); ``mcl.sim.landmarks`` simulates the range-to-landmarks
scenario. Every random number comes from the caller's ``np.random.Generator``.
"""
