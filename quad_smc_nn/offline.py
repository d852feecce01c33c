"""
Offline closed loop: the plant, a reference and a controller without ROS.

:func:`fly` flies one scenario in plain Python floats; :func:`fly_batch` flies
many at once as arrays (one element per world) and returns the same logs as
flying them one by one. Both compose the very objects the ROS nodes wrap.
"""

from dataclasses import dataclass, field, replace
import math
from typing import Any, Dict, List, Mapping, Optional, Sequence

import numpy as np

from quad_sim_node.plant import Quadrotor
from quad_smc_nn.params import (ControllerParams, DisturbanceParams, ParameterError, short,
                                SimParams, TrajectoryParams, VehicleParams)
from smc_nn_controller_node.controllers import make_controller
from trajectory_node.trajectories import make_trajectory

SECTIONS = {'vehicle': VehicleParams, 'sim': SimParams, 'disturbance': DisturbanceParams,
            'controller': ControllerParams, 'trajectory': TrajectoryParams}

# Logged per control sample; the metrics read the keys they need.
LOG_KEYS = ('t', 'state', 'position', 'position_ref', 'velocity_ref', 'yaw', 'yaw_ref',
            'thrust_torques', 'rotor_speeds', 'gains', 'surfaces', 'errors', 'demand',
            'disturbance')


@dataclass(frozen=True)
class Scenario:
    """Everything that defines one flight."""

    name: str = 'flight'
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    sim: SimParams = field(default_factory=SimParams)
    disturbance: DisturbanceParams = field(default_factory=DisturbanceParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    trajectory: TrajectoryParams = field(default_factory=TrajectoryParams)

    def __post_init__(self):
        d = self.disturbance
        try:
            self.vehicle.scaled(1.0 + d.mass_mismatch, 1.0 + d.inertia_mismatch)
        except ParameterError as err:
            raise ParameterError(f'disturbance.mass_mismatch/inertia_mismatch: the plant they '
                                 f'make is out of range ({err})') from None

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> 'Scenario':
        """Build from a mapping with optional sections named as in :data:`SECTIONS`."""
        return cls().with_(**_checked_sections(values))

    @classmethod
    def from_yaml(cls, path: Optional[str]) -> 'Scenario':
        """Return the scenario of a YAML file (the defaults for None); one-line errors."""
        import yaml
        if path is None:
            return cls()
        try:
            with open(path, encoding='utf-8') as stream:
                values = yaml.safe_load(stream) or {}
        except (OSError, yaml.YAMLError) as err:
            raise ParameterError(f'{path}: cannot read the scenario ({err})'.splitlines()[0])
        if not isinstance(values, dict):
            raise ParameterError(f'{path}: a scenario file is a mapping of sections')
        try:
            return cls.from_mapping(values)
        except ParameterError as err:
            raise ParameterError(f'{path}: {err}') from None

    def with_(self, **sections) -> 'Scenario':
        """Return a copy with some sections updated from mappings; ParameterError if bad."""
        changes: Dict[str, Any] = {}
        for key, update in _checked_sections(sections).items():
            if key == 'name':
                changes['name'] = str(update)
            else:
                changes[key] = getattr(self, key).updated(**update)
        return replace(self, **changes)

    def as_dict(self) -> Dict[str, Any]:
        """Return the scenario as nested plain dicts (YAML/JSON ready)."""
        out: Dict[str, Any] = {'name': self.name}
        out.update({k: getattr(self, k).as_dict() for k in SECTIONS})
        return out


class FlightDiverged(ArithmeticError):
    """A one-world flight whose state stopped being finite (one line for the user)."""

    @classmethod
    def at(cls, scenario: 'Scenario', t: float) -> 'FlightDiverged':
        """Return the error of ``scenario`` diverging after sim time t."""
        return cls(f'{scenario.name}: the flight diverged (its state is no longer finite) '
                   f'after t = {t:.3f} s')


def _checked_sections(values: Any) -> Dict[str, Any]:
    """Return ``values`` if it is a mapping of known sections to mappings, else raise."""
    if not isinstance(values, Mapping):
        raise ParameterError(f'scenario: expected a mapping of sections, got {short(values)}')
    unknown = sorted(set(values) - set(SECTIONS) - {'name'}, key=str)
    if unknown:
        raise ParameterError(f'scenario: unknown section {unknown[0]!r} (known: '
                             f'{", ".join(["name", *SECTIONS])})')
    out: Dict[str, Any] = {}
    for key, update in values.items():
        if key != 'name' and update is not None and not isinstance(update, Mapping):
            raise ParameterError(f'scenario: section {key!r} must be a mapping of '
                                 f'parameters, got {short(update)}')
        if key == 'name' and not isinstance(update, (str, int, float)):
            raise ParameterError(f'scenario: name must be a string, got {short(update)}')
        names = [k for k in (update or {}) if not isinstance(k, str)] if key != 'name' else []
        if names:
            raise ParameterError(f'{key}: unknown parameter {short(names[0])}')
        out[key] = dict(update or {}) if key != 'name' else update
    return out


def _check_batch(scenarios: Sequence[Scenario]) -> SimParams:
    sim = scenarios[0].sim
    if any(s.sim != sim for s in scenarios):
        raise ValueError('a batch must share its sim parameters (rates, duration, ground)')
    return sim


# What each log key records per sample, from (t, state, reference row, plant, controller).
_COLUMNS = {
    't': lambda t, x, r, p, c: (t,),
    'state': lambda t, x, r, p, c: x,
    'position': lambda t, x, r, p, c: (x[6], x[8], x[10]),
    'position_ref': lambda t, x, r, p, c: r[0:3],
    'velocity_ref': lambda t, x, r, p, c: r[3:6],
    'yaw': lambda t, x, r, p, c: (x[4],),
    'yaw_ref': lambda t, x, r, p, c: (r[9],),
    'thrust_torques': lambda t, x, r, p, c: p.inputs[:4],
    'rotor_speeds': lambda t, x, r, p, c: p.rotor_speeds,
    'gains': lambda t, x, r, p, c: c.gains(),
    'surfaces': lambda t, x, r, p, c: c.surfaces,
    'errors': lambda t, x, r, p, c: c.errors,
    'demand': lambda t, x, r, p, c: c.demand,
    'disturbance': lambda t, x, r, p, c: p.disturbance(),
}
_SCALAR_KEYS = ('t', 'yaw', 'yaw_ref')


class _Recorder:
    """
    Collects one row per control sample and stacks them at the end.

    One world: every row is extended onto one flat list per key (reshaped at the
    end: far cheaper than a list of rows). A batch: rows of per-world arrays.
    """

    def __init__(self, keys, batched: bool):
        self.batched = batched
        self.rows: Dict[str, List] = {k: [] for k in keys}
        self.columns = [(_COLUMNS[k], self.rows[k].append if batched else self.rows[k].extend)
                        for k in keys]

    def add(self, t, x, ref_row, plant, controller):
        for column, add in self.columns:
            add(column(t, x, ref_row, plant, controller))

    def arrays(self, samples: int) -> Dict[str, np.ndarray]:
        out = {}
        for key, rows in self.rows.items():
            data = np.asarray(rows, dtype=float)
            if not self.batched:
                data = data.reshape(samples, -1)
            if key in _SCALAR_KEYS:
                data = data[:, 0]
            out[key] = data
        return out


def _reference_columns(trajectories, kinds, t, worlds):
    """Return the reference components at t (with worlds, one element per world)."""
    samples = [tr.sample(t) for tr in trajectories]
    flat = [[*r.position, *r.velocity, *r.acceleration, r.yaw, r.yaw_rate, r.yaw_acceleration]
            for r in samples]
    if worlds is None:
        row = flat[0]
    else:
        row = list(np.asarray(flat)[kinds].T)
    return (tuple(row[0:3]), tuple(row[3:6]), tuple(row[6:9]), row[9], row[10], row[11]), row


def _fly(scenarios: Sequence[Scenario], batched: bool,
         keys: Optional[Sequence[str]]) -> Dict[str, np.ndarray]:
    sim = _check_batch(scenarios)
    if batched:
        plant = Quadrotor([s.vehicle for s in scenarios], sim, [s.disturbance for s in scenarios])
        controller = make_controller([s.vehicle for s in scenarios],
                                     [s.controller for s in scenarios], sim.control_period)
    else:
        s = scenarios[0]
        plant = Quadrotor(s.vehicle, sim, s.disturbance)
        controller = make_controller(s.vehicle, s.controller, sim.control_period)
    distinct = sorted({s.trajectory for s in scenarios}, key=lambda p: repr(p))
    trajectories = [make_trajectory(p) for p in distinct]
    kinds = np.array([distinct.index(s.trajectory) for s in scenarios])
    samples = int(round(sim.duration * sim.control_rate))
    if samples < 1:
        raise ParameterError(f'sim.duration: {sim.duration:g} s holds no control sample: an '
                             'offline flight needs at least one control period')
    worlds = len(scenarios) if batched else None
    steps, period = sim.steps_per_control, sim.control_period
    keys = LOG_KEYS if keys is None else tuple(keys)
    if not controller.gains():
        keys = tuple(k for k in keys if k != 'gains')
    log = _Recorder(keys, batched)
    for k in range(samples):
        t = k * period
        ref, ref_row = _reference_columns(trajectories, kinds, t, worlds)
        # Floats: math.sin(inf) raises where numpy gives nan (a batch flies on).
        try:
            plant.command(controller.compute(plant.measure(), ref))
        except (ValueError, OverflowError):
            if batched or all(math.isfinite(v) for v in plant.state):
                raise
            raise FlightDiverged.at(scenarios[0], t) from None
        log.add(t, plant.state, ref_row, plant, controller)
        try:
            plant.step(steps)
        except (ValueError, OverflowError):  # only a non-finite state makes RK4's math raise
            if batched:
                raise
            raise FlightDiverged.at(scenarios[0], t) from None
    arrays = log.arrays(samples)
    arrays['final_state'] = np.asarray(plant.state, dtype=float)
    return arrays


def fly(scenario: Scenario, keys: Optional[Sequence[str]] = None) -> Dict[str, np.ndarray]:
    """Fly one scenario; return its log (arrays over control samples)."""
    return _fly([scenario], False, keys)


def fly_batch(scenarios: Sequence[Scenario],
              keys: Optional[Sequence[str]] = None) -> List[Dict[str, np.ndarray]]:
    """
    Fly many scenarios at once as arrays; return one log per scenario.

    The worlds must share their sim parameters; PID and SMC worlds are flown as
    separate batches. The logs equal those of :func:`fly`, world by world.
    """
    if not scenarios:
        return []
    groups: Dict[bool, List[int]] = {}
    for i, s in enumerate(scenarios):
        groups.setdefault(s.controller.kind == 'pid', []).append(i)
    logs: List[Optional[Dict[str, np.ndarray]]] = [None] * len(scenarios)
    for indices in groups.values():
        arrays = _fly([scenarios[i] for i in indices], True, keys)
        for i, world_log in zip(indices, _split(arrays, len(indices))):
            logs[i] = world_log
    return logs  # type: ignore[return-value]


def _split(arrays: Dict[str, np.ndarray], worlds: int) -> List[Dict[str, np.ndarray]]:
    """Cut a batched log (worlds on the last axis) into per-world logs."""
    return [{key: value if key == 't' else value[..., i] for key, value in arrays.items()}
            for i in range(worlds)]
