"""Localize the robot in a bundled Wean Hall log with the default filter (pure mcl, no cache).

Run from the repository root: ``python examples/quickstart.py`` (about a minute).
"""

import numpy as np

from converters.bundled import bundled_log_path, bundled_map_path
from converters.convert import read_log_via_mcap
from mcl import FilterConfig, prepare_map, run_filter

log = read_log_via_mcap(bundled_log_path("robotdata1"), bundled_map_path())
assert log.grid is not None
config = FilterConfig()  # beam model on a range table built in memory, global initialization
result = run_filter(log.scans, prepare_map(log.grid, config), config, seed=0, smooth=False)
x, y, theta = result.pose[-1]
agreement = float(np.nanmedian(result.scan_agreement[-50:]))
localized = result.converged_index >= 0 and agreement >= 0.85
print(f"final pose: x = {x:.2f} m, y = {y:.2f} m, theta = {np.degrees(theta):.1f} deg")
print(f"scan agreement (median of the last 50 scans): {agreement:.3f}")
print("localized" if localized else "not localized")
