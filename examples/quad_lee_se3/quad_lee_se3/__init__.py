"""
quad_lee_se3: a quad_smc_nn plugin with a geometric SE(3) controller and a waypoint path.

Its modules are loaded by the registries of quad_smc_nn (entry points), not from here.
The trajectory registry is read when ``quad_smc_nn.core.trajectories`` is first
imported, and it imports :mod:`quad_lee_se3.waypoints` then; importing that module
first would hand the registry a half-loaded module (a circular import, and the
trajectory left out). So this package imports the trajectory base before any of its
modules loads: whichever is imported first, the registry's import comes first.
"""

import quad_smc_nn.core.trajectories  # noqa: F401 (the registry first; see above)
