"""
The controller and trajectory contracts as checks a package's own tests call (docs/plugins.md).

``check_controller(NAME)`` (a registered controller) or ``check_controller(ENTRY)`` (a
:class:`quad_smc_nn.core.cascade.Registered` not registered yet) runs every check of
:data:`CHECKS` offline, on the plant and the references of the package, and raises
:class:`ContractError` with one line at the first that fails; it returns the names of
the checks passed. No pytest, no ROS: call it from any test. ``check_trajectory(NAME)``
(or a Trajectory class) does the same for a trajectory. ``check_graph_flight(NAME)``
flies a controller through the real graph (``quad_bringup run``: its processes over DDS
on this machine) and checks that the lockstep flight is the offline one. This package's
controllers and trajectories pass them in its own tests (test/unit/test_contract_kit.py,
test/graph/test_plugin_flights.py).
"""

import glob
import math
import os
import random
import subprocess
import sys
import tempfile
from typing import Callable, Dict, List, Optional, Sequence, Union

import numpy as np
from quad_smc_nn.core.cascade import Registered, telemetry_labels
from quad_smc_nn.core.controllers import ControllerParams, CONTROLLERS
from quad_smc_nn.core.params import ParameterError, ParamGroup
from quad_smc_nn.core.plant import Quadrotor
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.core.state import X, Y, Z
from quad_smc_nn.core.trajectories import (contract_check as trajectory_contract,
                                           make_trajectory, PLUGIN_PROBLEMS, TRAJECTORIES)
import yaml

PAPER_CASES = tuple((trajectory, gain) for trajectory in ('circle', 'spiral', 'lemniscate')
                    for gain in (0.0, 0.8))
HOVER_TOLERANCE = 0.05  # m: from the hover state, the vehicle stays this close to it
BATCH_TOLERANCE = 1e-9  # relative: the batched form against the worlds flown alone
# A trajectory's derivatives against central differences (step DIFFERENCE_STEP) over its
# first DERIVATIVE_SPAN seconds: |analytic - difference| <= this x (1 + the largest value).
DERIVATIVE_TOLERANCE = 1e-6
DIFFERENCE_STEP = 1e-4  # s
DERIVATIVE_SPAN = 60.0  # s
GRAPH_TOLERANCE = 1e-6  # m: the lockstep graph's positions against the offline core's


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


def _trajectory_class(what: Union[str, type]) -> type:
    if not isinstance(what, str):
        return what
    if what in PLUGIN_PROBLEMS:
        raise ContractError(PLUGIN_PROBLEMS[what])
    if what not in TRAJECTORIES:
        raise ContractError(f'{what!r} is not a registered trajectory (known: '
                            f'{", ".join(TRAJECTORIES)})')
    return TRAJECTORIES[what]


def _fields(reference) -> np.ndarray:
    """Return a Reference's 12 values (position, velocity, acceleration, yaw, its rates)."""
    return np.array([*reference.position, *reference.velocity, *reference.acceleration,
                     *reference[3:]], dtype=float)


def check_trajectory(what: Union[str, type]) -> List[str]:
    """
    Check a trajectory (a registered name or a Trajectory class); return the checks run.

    ``contract``: a Trajectory subclass built with no arguments whose sample of an array
    of times is finite, field by field an array of those times; ``derivatives``: its
    velocity, acceleration, yaw rate and yaw acceleration are the derivatives of its
    position, velocity, yaw and yaw rate (central differences, DERIVATIVE_TOLERANCE);
    ``scalar``: a float time gives what the array gives at that time (1e-12).
    """
    cls = _trajectory_class(what)
    label = getattr(cls, 'name', '') or repr(cls)
    broken = trajectory_contract(getattr(cls, 'name', ''), cls)
    if broken:
        raise ContractError(f'trajectory {label}: {broken}')
    trajectory = cls()
    t = np.linspace(0.0, DERIVATIVE_SPAN, 601) + 0.0123  # off any round knot time
    at, ahead, behind = (_fields(trajectory.sample(t + d)) for d in (
        0.0, DIFFERENCE_STEP, -DIFFERENCE_STEP))
    slopes = (ahead - behind) / (2.0 * DIFFERENCE_STEP)
    names = ('velocity', 'acceleration', 'yaw rate', 'yaw acceleration')
    for name, analytic, of in zip(names, (at[3:6], at[6:9], at[10], at[11]),
                                  (slopes[0:3], slopes[3:6], slopes[9], slopes[10])):
        error = np.abs(np.asarray(analytic) - np.asarray(of))
        bound = DERIVATIVE_TOLERANCE * (1.0 + np.abs(analytic).max())
        if error.max() > bound:
            k = np.unravel_index(error.argmax(), error.shape)[-1]
            raise ContractError(f'trajectory {label}: its {name} is not the derivative (at t = '
                                f'{t[k]:.3f} s off by {error.max():.3g}, bound {bound:.3g})')
    for k in (0, 137, 600):
        one = _fields(trajectory.sample(float(t[k])))
        if not np.allclose(one, at[:, k], rtol=1e-12, atol=1e-12):
            raise ContractError(f'trajectory {label}: sample({t[k]:.3f}) differs from the same '
                                'time in an array of times')
    return ['contract', 'derivatives', 'scalar']


def check_graph_flight(name: str, trajectory: str = 'circle', duration: float = 3.0,
                       gain: float = 0.8, out: Optional[str] = None) -> float:
    """
    Fly controller ``name`` through the real graph in lockstep and the same flight offline.

    Runs ``quad_bringup run`` of this interpreter's environment (its nodes in their own
    processes, over DDS kept on this machine: ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and
    ROS_DOMAIN_ID, a random one unless set), reads its bag and raises ContractError
    unless every recorded position is the offline core's within GRAPH_TOLERANCE; returns
    the largest difference (m). ``out``: where the run goes (else a temporary folder).
    """
    from quad_smc_nn.bag.flight_log import flight_log, load_scenario
    from quad_smc_nn.core.offline import fly

    if name not in CONTROLLERS:
        _Subject(name)  # its one line
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', str(random.randint(1, 101)))
    with tempfile.TemporaryDirectory(prefix='quad_kit_') as scratch:
        folder = out or os.path.join(scratch, 'run')
        program = os.path.join(os.path.dirname(sys.executable), 'quad_bringup')
        run = subprocess.run(
            [program, 'run', '--controller', name, '--trajectory', trajectory, '--gains',
             str(gain), '--duration', str(duration), '--time-mode', 'lockstep', '--no-eval',
             '--quiet', '--out', folder], capture_output=True, text=True, env=env,
            timeout=120 + 20 * duration)
        if run.returncode != 0:
            last = (run.stderr.strip().splitlines() or ['(nothing on stderr)'])[-1]
            raise ContractError(f'{name}: its graph flight failed (exit {run.returncode}): '
                                f'{last}')
        bag = glob.glob(os.path.join(folder, 'bag', '*.mcap'))[0]
        scenario = load_scenario(os.path.join(folder, 'bag', 'scenario.yaml'), record=True)
        log, _ = flight_log(bag, scenario)
    offline = fly(scenario, keys=('t', 'position'))
    graph = np.asarray(log['state'], dtype=float)[:, [X, Y, Z]]
    if len(graph) != len(offline['t']):
        raise ContractError(f'{name}: the graph logged {len(graph)} samples, the offline core '
                            f'{len(offline["t"])}')
    difference = float(np.abs(graph - offline['position']).max())
    if not difference <= GRAPH_TOLERANCE:
        raise ContractError(f'{name}: its lockstep graph flight left the offline one by '
                            f'{difference:.3g} m (at most {GRAPH_TOLERANCE} m)')
    return difference
