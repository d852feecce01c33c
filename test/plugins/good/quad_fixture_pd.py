"""
A controller from another package, for the tests: what a plugin writes (docs/plugins.md).

``fixture_pd``: the PID baseline's laws with its integral off, under a group of its own
(``fixture_pd.*``). Registered by this folder's dist-info (entry_points.txt), found
when the folder is on sys.path (PYTHONPATH), as an installed package would be.
"""

from dataclasses import dataclass

import numpy as np

from quad_smc_nn.core.cascade import Registered
from quad_smc_nn.core.controllers import PidController, PidParams
from quad_smc_nn.core.params import ParamGroup, spec


@dataclass(frozen=True)
class FixturePdParams(PidParams):
    """The fixture's group: the PID's fields under its own name, the integral off."""

    GROUP = 'fixture_pd'
    position_kp: float = spec(8.0, '1/s^2', 'position proportional gain', 0.0, 1e3)
    position_ki: float = spec(0.0, '1/s^3', 'position integral gain (off)', 0.0, 1e3)
    position_kd: float = spec(5.0, '1/s', 'position derivative gain', 0.0, 1e3)
    integral_limit: float = spec(0.0, 'm s', 'position integrator clamp', 0.0, 1e3)


class FixturePd(PidController):
    """PD on position and attitude (the PID baseline without its integral)."""

    kind = 'fixture_pd'
    Params = FixturePdParams


@dataclass(frozen=True)
class BadDefaultParams(ParamGroup):
    """A group whose default is outside its own range (a broken plugin)."""

    GROUP = 'fixture_bad_default'
    position_kp: float = spec(-1.0, '1/s^2', 'a default below its minimum', 0.0, 1e3)


class BadDefault(PidController):
    """Broken: its group's default is out of range."""

    Params = BadDefaultParams


ENTRY = Registered(FixturePd, 'PD (fixture)', 'the PID baseline without its integral')
BAD_DEFAULT = Registered(BadDefault, 'bad', 'a default out of range')


class RaisesInFlight(FixturePd):
    """Broken: its compute raises once the vehicle is above 0.5 m."""

    def compute(self, x, ref):
        if (np.asarray(x[10]) > 0.5).any():  # (a batch: any world above 0.5 m)
            raise ZeroDivisionError('fixture: a bug in compute')
        return super().compute(x, ref)


RAISES = Registered(RaisesInFlight, 'raises', 'raises in flight')
