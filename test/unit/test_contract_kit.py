"""
The contract kit (quad_smc_nn/testing.py): every built-in passes, each broken copy fails.

Controllers and trajectories alike.

Each broken copy below breaks one rule of the contract in the way a plugin could; the
check of that rule must fail on it with one line, and the checks of the other rules
must not mind it (so that a failure points at its cause).
"""

from dataclasses import dataclass
import math

import numpy as np
import pytest
from quad_smc_nn.core.cascade import Registered
from quad_smc_nn.core.controllers import CONTROLLERS, PidController, PidParams
from quad_smc_nn.core.ops import ops_of
from quad_smc_nn.core.params import spec
from quad_smc_nn.core.trajectories import Circle, Lemniscate, Spiral, TRAJECTORIES
from quad_smc_nn.testing import check_controller, check_trajectory, CHECKS, ContractError


@pytest.mark.parametrize('kind', list(CONTROLLERS))
def test_every_registered_controller_passes_the_kit(kind):
    assert check_controller(kind) == list(CHECKS)


def test_an_unknown_name_is_one_line():
    with pytest.raises(ContractError, match="'lqr' is not a registered controller"):
        check_controller('lqr')


class NotFinite(PidController):
    def compute(self, x, ref):
        speeds = super().compute(x, ref)
        return (math.nan,) + tuple(speeds[1:]) if x[10] > 0.5 else speeds


class TooFast(PidController):
    def compute(self, x, ref):
        return tuple(3.0 * s for s in super().compute(x, ref))


class Noisy(PidController):
    def compute(self, x, ref):
        return tuple(s + np.random.default_rng().normal(0.0, 1e-3)
                     for s in super().compute(x, ref))


class Climbs(PidController):
    """Open loop: a little more than the hover speed on every rotor, whatever the state."""

    def compute(self, x, ref):
        super().compute(x, ref)
        return (1.01 * self.vehicles[0].hover_speed,) * 4


class Remembers(PidController):
    """A state of its own that reset() does not restore."""

    samples = 0

    def compute(self, x, ref):
        self.samples += 1
        return tuple(s + 1e-3 * self.samples for s in super().compute(x, ref))


class Relabels(PidController):
    calls = 0

    def telemetry(self):
        self.calls += 1
        out = super().telemetry()
        return dict(out, adaptive=(0.0,) * 6) if self.calls > 10 else out


class Forgets(PidController):
    CARRIES = ('roll_filter', 'pitch_filter', 'omega_bar')  # not its integral


class BatchOnly(PidController):
    def compute(self, x, ref):
        speeds = super().compute(x, ref)
        return tuple(s + 1e-3 for s in speeds) if self.batched else speeds


@dataclass(frozen=True)
class OutOfRangeParams(PidParams):
    GROUP = 'out_of_range'
    position_kp: float = spec(-1.0, '1/s^2', 'below its minimum', 0.0, 1e3)


class OutOfRange(PidController):
    Params = OutOfRangeParams


BROKEN = [(NotFinite, 'commands', 'not four finite speeds'),
          (TooFast, 'commands', 'not four finite speeds in [0,'),
          (Noisy, 'determinism', 'the same flight twice gave other commands'),
          (Climbs, 'hover', 'from the hover state it drifted'),
          (Remembers, 'reset', 'after reset() its commands differ'),
          (Relabels, 'telemetry', 'its telemetry labels changed'),
          (Forgets, 'retune', 'after a retune with the same parameters'),
          (BatchOnly, 'batched', 'its batched form differs from world 0'),
          (OutOfRange, 'group', 'out_of_range.position_kp: -1.0 is below the minimum')]


@pytest.mark.parametrize('cls, check, words', BROKEN, ids=[c.__name__ for c, _, _ in BROKEN])
def test_a_broken_copy_fails_the_check_of_what_it_breaks_in_one_line(cls, check, words):
    entry = Registered(cls, cls.__name__, 'broken on purpose')
    with pytest.raises(ContractError) as error:
        check_controller(entry, checks=[check])
    message = str(error.value)
    assert words in message and message.startswith(f'{cls.__name__}: ') and '\n' not in message
    assert check_controller(Registered(PidController, 'PID', ''), checks=[check]) == [check]


def test_a_controller_without_the_batched_form_is_flown_world_by_world(monkeypatch):
    from quad_smc_nn.analysis import campaign
    from quad_smc_nn.analysis.flight_metrics import fly_metrics
    from quad_smc_nn.core.offline import fly, fly_batch
    from quad_smc_nn.core.scenario import Scenario
    scenarios = [Scenario().with_(sim={'duration': 0.5}, controller={'kind': kind},
                                  disturbance={'wind_x': wind})
                 for kind in ('pid', 'smc_nn') for wind in (0.0, 1.0)]
    long = [s.with_(sim={'duration': 10.5}) for s in scenarios[:2]]  # PID (metrics: > 10 s)
    batched, with_batch = fly_batch(scenarios), fly_metrics(long)
    assert len(campaign.batched_groups(scenarios, 2)) == 2
    assert campaign.unbatched_line(scenarios) is None
    monkeypatch.setattr(PidController, 'BATCHED', False)
    assert len(campaign.batched_groups(scenarios, 2)) == 1  # PID's group flies one by one
    assert campaign.unbatched_line(scenarios) == ('campaign: no batched form, flown world by '
                                                  'world: pid (2 flights)')
    for log, one, scenario in zip(fly_batch(scenarios), batched, scenarios):
        exact = fly(scenario) if scenario.controller.kind == 'pid' else one
        for key in ('position', 'rotor_speeds', 'final_state'):
            assert log[key].shape == one[key].shape
            np.testing.assert_array_equal(log[key], exact[key])
    for got, want in zip(fly_metrics(long), with_batch):  # the campaign's path
        assert got.keys() == want.keys()
        assert got['rmse_3d'] == pytest.approx(want['rmse_3d'], rel=1e-9)
    assert 'batched' not in check_controller('pid', duration=0.5)


@pytest.mark.parametrize('kind', list(TRAJECTORIES))
def test_every_registered_trajectory_passes_the_kit(kind):
    assert check_trajectory(kind) == ['contract', 'derivatives', 'scalar']


class SlowYaw(Circle):
    """Broken: its yaw rate is 1 % short of the derivative of its yaw."""

    def sample(self, t):
        ref = super().sample(t)
        return ref._replace(yaw_rate=0.99 * ref.yaw_rate)


class LaggingVelocity(Lemniscate):
    """Broken: its velocity is the derivative of its position a millisecond earlier."""

    def sample(self, t):
        return super().sample(t)._replace(velocity=super().sample(t - 1e-3).velocity)


class Kinked(Spiral):
    """Broken: its acceleration misses a step of 0.01 m/s^2 after t = 20 s."""

    def sample(self, t):
        ref = super().sample(t)
        ax, ay, az = ref.acceleration
        return ref._replace(acceleration=(ax, ay, az + 0.01 * (ops_of(t).clip(t - 20.0, 0.0, 1e-9)
                                                               * 1e9)))


class FloatsOnly(Circle):
    """Broken: a float time is read in degrees of its phase, an array in radians."""

    def sample(self, t):
        return super().sample(t * 1.001 if isinstance(t, float) else t)


@pytest.mark.parametrize('cls, words', [
    (SlowYaw, 'its yaw rate is not the derivative'),
    (LaggingVelocity, 'its velocity is not the derivative'),
    (Kinked, 'its acceleration is not the derivative'),
    (FloatsOnly, 'sample(0.012) differs from the same time in an array of times'),
    (type('Unnamed', (Circle,), {'name': ''}), 'its class sets no name')])
def test_a_broken_trajectory_fails_the_kit_in_one_line(cls, words):
    with pytest.raises(ContractError) as failure:
        check_trajectory(cls)
    assert words in str(failure.value) and '\n' not in str(failure.value)
