"""
A trajectory from another package, for the tests: what a plugin writes (docs/plugins.md).

``fixture_line``: a straight climb. A module of its own that imports only the
trajectory base: the trajectory registry loads it while ``quad_smc_nn.core`` loads.
"""

from quad_smc_nn.core.trajectories import Reference, Trajectory


class FixtureLine(Trajectory):
    """A trajectory from another package: a straight climb at constant velocity."""

    name = 'fixture_line'
    doc = 'a straight line from (0, 0, 1) at (0.1, 0.05, 0.02) m/s (fixture)'

    def sample(self, t):
        zero = 0.0 * t
        return Reference((0.1 * t, 0.05 * t, 1.0 + 0.02 * t),
                         (zero + 0.1, zero + 0.05, zero + 0.02), (zero,) * 3, zero, zero, zero)


class NotFinite(FixtureLine):
    """Broken: its reference is not finite."""

    name = 'fixture_not_finite'

    def sample(self, t):
        ref = super().sample(t)
        return ref._replace(yaw=ref.yaw + float('nan'))


NOT_A_CLASS = 'a string'  # broken: the entry point names no class
