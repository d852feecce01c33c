"""
The controller contract as checks a package's own tests call (docs/plugins.md).

``check_controller(NAME)`` (a registered controller) or ``check_controller(ENTRY)`` (a
:class:`quad_smc_nn.core.cascade.Registered` not registered yet) runs every check of
:data:`CHECKS` offline, on the plant and the references of the package, and raises
:class:`ContractError` with one line at the first that fails; it returns the names of
the checks passed. No pytest, no ROS: call it from any test. This package's four
controllers pass it in its own tests (test/unit/test_contract_kit.py).
"""

import math
from typing import Callable, Dict, List, Sequence, Union

import numpy as np
from quad_smc_nn.core.cascade import Registered, telemetry_labels
from quad_smc_nn.core.controllers import ControllerParams, CONTROLLERS
from quad_smc_nn.core.params import ParameterError, ParamGroup
from quad_smc_nn.core.plant import Quadrotor
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.core.state import X, Y, Z
from quad_smc_nn.core.trajectories import make_trajectory
import yaml

PAPER_CASES = tuple((trajectory, gain) for trajectory in ('circle', 'spiral', 'lemniscate')
                    for gain in (0.0, 0.8))
HOVER_TOLERANCE = 0.05  # m: from the hover state, the vehicle stays this close to it
BATCH_TOLERANCE = 1e-9  # relative: the batched form against the worlds flown alone


class ContractError(AssertionError):
    """A controller that breaks the contract; the message is one line naming the check."""


class _Subject:
    """The controller under test: its entry, its common group, its own group's defaults."""

    def __init__(self, what: Union[str, Registered]):
        if isinstance(what, str):
            if what not in CONTROLLERS:
                raise ContractError(f'{what!r} is not a registered controller (known: '
                                    f'{", ".join(CONTROLLERS)})')
            self.name, self.entry = what, CONTROLLERS[what]
            self.params = ControllerParams(kind=what)
        else:
            self.name, self.entry, self.params = what.label, what, ControllerParams()
        self.group = self.entry.group

    def build(self, scenario: Scenario, worlds: int = 0):
        """Return a fresh controller for ``scenario`` (a batch of ``worlds`` if > 0)."""
        vehicle, tuning = scenario.vehicle, self.group()
        if worlds:
            return self.entry.cls([vehicle] * worlds, [self.params] * worlds,
                                  [tuning] * worlds, scenario.sim.control_period)
        return self.entry.cls(vehicle, self.params, tuning, scenario.sim.control_period)


def _scenario(trajectory: str, gain: float, duration: float, **sim) -> Scenario:
    return Scenario().with_(sim={'duration': duration, **sim}, trajectory={'kind': trajectory},
                            disturbance={f'gain_{k}': gain for k in 'abcd'})


def _fly(subject: _Subject, scenario: Scenario, controller=None,
         each: Callable = None) -> List[tuple]:
    """Fly the closed loop; return every command (``each(controller, state)`` after each)."""
    sim = scenario.sim
    controller = controller or subject.build(scenario)
    plant = Quadrotor(scenario.vehicle, sim, scenario.disturbance)
    reference = make_trajectory(scenario.trajectory)
    if sim.start == 'on_path':
        plant.start_on(reference.sample(0.0))
    commands = []
    for k in range(int(round(sim.duration * sim.control_rate))):
        speeds = tuple(float(v) for v in controller.compute(
            plant.measure(), reference.sample(k * sim.control_period)))
        commands.append(speeds)
        if not all(math.isfinite(v) for v in speeds):
            return commands
        plant.command(speeds)
        plant.step(sim.steps_per_control)
        if each is not None:
            each(controller, plant.state)
    return commands


def check_group(subject: _Subject, duration: float) -> None:
    """Its group: a ParamGroup, defaults in their ranges, a YAML round trip, a section."""
    group = subject.group
    if not (isinstance(group, type) and issubclass(group, ParamGroup) and group.GROUP):
        raise ContractError(f'{subject.name}: Params is not a ParamGroup with a GROUP name')
    try:
        defaults = group()
        again = group.from_mapping(yaml.safe_load(yaml.safe_dump(defaults.as_dict())))
    except ParameterError as error:
        raise ContractError(f'{subject.name}: its group {group.GROUP}: {error}') from None
    if again != defaults:
        raise ContractError(f'{subject.name}: its group does not survive a YAML round trip')


def check_commands(subject: _Subject, duration: float) -> None:
    """Finite rotor speeds within [0, w_max] over the paper's cases."""
    for trajectory, gain in PAPER_CASES:
        scenario = _scenario(trajectory, gain, duration)
        top = scenario.vehicle.rotor_speed_max * (1.0 + 1e-9)
        for k, speeds in enumerate(_fly(subject, scenario)):
            if not all(math.isfinite(v) and 0.0 <= v <= top for v in speeds):
                raise ContractError(
                    f'{subject.name}: {trajectory} at A..D = {gain:g}: the command at t = '
                    f'{k * scenario.sim.control_period:.3f} s is {speeds}, not four finite '
                    f'speeds in [0, {top:.1f}] rad/s')


def check_determinism(subject: _Subject, duration: float) -> None:
    """Two fresh controllers, the same flight: the same commands."""
    scenario = _scenario('circle', 0.8, duration)
    if _fly(subject, scenario) != _fly(subject, scenario):
        raise ContractError(f'{subject.name}: the same flight twice gave other commands')


def check_hover(subject: _Subject, duration: float) -> None:
    """From the hover state, the vehicle holds the hover point."""
    scenario = _scenario('hover', 0.0, duration, start='on_path').with_(
        trajectory={'hover_z': 1.0})
    distances = []
    _fly(subject, scenario, each=lambda controller, x: distances.append(
        math.dist((x[X], x[Y], x[Z]), (0.0, 0.0, 1.0))))
    if not max(distances) <= HOVER_TOLERANCE:
        raise ContractError(f'{subject.name}: from the hover state it drifted '
                            f'{max(distances):.3g} m from the hover point (at most '
                            f'{HOVER_TOLERANCE} m)')


def check_reset(subject: _Subject, duration: float) -> None:
    """After reset(), the same commands as a fresh controller."""
    scenario = _scenario('circle', 0.8, duration)
    used = subject.build(scenario)
    _fly(subject, scenario, used)
    used.reset()
    if _fly(subject, scenario, used) != _fly(subject, scenario):
        raise ContractError(f'{subject.name}: after reset() its commands differ from a fresh '
                            "controller's")


def check_telemetry(subject: _Subject, duration: float) -> None:
    """Telemetry: the same labels at every sample, finite values, one per label."""
    seen: Dict[tuple, int] = {}

    def look(controller, _):
        telemetry = controller.telemetry()
        labels = telemetry_labels(telemetry)
        values = [v for section in telemetry.values() for v in section]
        if len(values) != len(labels) - 1 or not all(math.isfinite(float(v)) for v in values):
            raise ContractError(f'{subject.name}: its telemetry {labels} holds {values}')
        seen[labels] = seen.get(labels, 0) + 1

    _fly(subject, _scenario('lemniscate', 0.8, duration), each=look)
    if len(seen) != 1:
        raise ContractError(f'{subject.name}: its telemetry labels changed: {list(seen)}')


def check_retune(subject: _Subject, duration: float) -> None:
    """Check that a retune changing nothing changes no command (it carries what it needs)."""
    scenario = _scenario('spiral', 0.8, duration)
    alone, retuned = subject.build(scenario), subject.build(scenario)
    half = int(round(duration * scenario.sim.control_rate)) // 2
    reference = make_trajectory(scenario.trajectory)
    plant = Quadrotor(scenario.vehicle, scenario.sim, scenario.disturbance)
    for k in range(2 * half):
        if k == half:
            retuned = retuned.retuned(subject.params, subject.group())
        x, ref = plant.measure(), reference.sample(k * scenario.sim.control_period)
        speeds, again = alone.compute(x, ref), retuned.compute(x, ref)
        if tuple(speeds) != tuple(again):
            raise ContractError(f'{subject.name}: after a retune with the same parameters its '
                                f'command differs at sample {k} (CARRIES or RESTARTS lack a '
                                'state)')
        plant.command(speeds)
        plant.step(scenario.sim.steps_per_control)


def check_batched(subject: _Subject, duration: float) -> None:
    """Check the batched form (arrays, a world each) against each world flown alone."""
    scenario = _scenario('circle', 0.8, duration)
    worlds = 3
    batch = subject.build(scenario, worlds)
    alone = [subject.build(scenario) for _ in range(worlds)]
    plant = Quadrotor(scenario.vehicle, scenario.sim, scenario.disturbance)
    reference = make_trajectory(scenario.trajectory)
    for k in range(int(round(duration * scenario.sim.control_rate))):
        x = np.asarray(plant.measure(), dtype=float)
        x = np.stack([x, x + 0.01, x - 0.01], axis=1)  # three worlds, three states
        ref = reference.sample(k * scenario.sim.control_period)
        together = np.asarray(batch.compute(x, ref), dtype=float)
        for w, single in enumerate(alone):
            one = np.asarray(single.compute(list(x[:, w]), ref), dtype=float)
            if not np.allclose(together[:, w], one, rtol=BATCH_TOLERANCE, atol=1e-9):
                raise ContractError(f'{subject.name}: its batched form differs from world {w} '
                                    f'flown alone at sample {k}: {together[:, w]} against {one}')
        plant.command(tuple(together[:, 0]))
        plant.step(scenario.sim.steps_per_control)


CHECKS = {'group': check_group, 'commands': check_commands, 'determinism': check_determinism,
          'hover': check_hover, 'reset': check_reset, 'telemetry': check_telemetry,
          'retune': check_retune, 'batched': check_batched}


def check_controller(what: Union[str, Registered], duration: float = 3.0,
                     checks: Sequence[str] = tuple(CHECKS)) -> List[str]:
    """Run ``checks`` on a controller; return the names of those run, or raise ContractError."""
    subject = _Subject(what)
    ran = [n for n in checks if n != 'batched' or subject.entry.cls.BATCHED]
    for name in ran:  # (one without the batched form: no batched check)
        CHECKS[name](subject, duration)
    return ran
