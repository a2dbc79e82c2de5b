# TRANSITIONAL SHIM
from mcl.sim.landmarks import LANDMARK_SITES_M as LANDMARK_SITES_M
from mcl.sim.landmarks import ROUTE_M as ROUTE_M
from mcl.sim.landmarks import LandmarkScenario as LandmarkScenario
from mcl.sim.landmarks import LandmarkScenarioParams as LandmarkScenarioParams
from mcl.sim.landmarks import scenario_grid as scenario_grid
from mcl.sim.landmarks import simulate_landmarks as simulate_landmarks
