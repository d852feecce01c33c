"""
Offline closed loop: the plant, a reference and a controller without ROS.

:func:`fly` flies one scenario in plain Python floats; :func:`fly_batch` flies
many at once as arrays (one element per world) and returns the same logs as
flying them one by one. Both compose the very objects the ROS nodes wrap.
"""

import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from quad_smc_nn.core.controllers import CONTROLLERS, make_controller
from quad_smc_nn.core.params import ControllerFailed, FlightDiverged, ParameterError, SimParams
from quad_smc_nn.core.plant import Quadrotor
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.core.state import PSI, X, Y, Z
from quad_smc_nn.core.trajectories import make_trajectory, Reference

# Logged per control sample; the metrics read the keys they need.
LOG_KEYS = ('t', 'state', 'position', 'position_ref', 'velocity_ref', 'yaw', 'yaw_ref',
            'thrust_torques', 'rotor_speeds', 'rotor_command', 'gains', 'surfaces', 'errors',
            'demand', 'disturbance', 'adaptive')


def shared_sim(sim: SimParams) -> SimParams:
    """Return what worlds of one batch must share: the sim parameters but the rotor lag."""
    return sim.updated(motor_time_constant=0.0)


def _check_batch(scenarios: Sequence[Scenario]) -> SimParams:
    sim = scenarios[0].sim
    shared = shared_sim(sim)
    if any(shared_sim(s.sim) != shared for s in scenarios):
        raise ValueError('a batch must share its sim parameters (rates, duration, ground)')
    return sim


# What each log key records per sample, from (t, state, reference row, plant, controller).
_COLUMNS = {
    't': lambda t, x, r, p, c: (t,),
    'state': lambda t, x, r, p, c: x,
    'position': lambda t, x, r, p, c: (x[X], x[Y], x[Z]),
    'position_ref': lambda t, x, r, p, c: r[0:3],
    'velocity_ref': lambda t, x, r, p, c: r[3:6],
    'yaw': lambda t, x, r, p, c: (x[PSI],),
    'yaw_ref': lambda t, x, r, p, c: (r[9],),
    'thrust_torques': lambda t, x, r, p, c: p.inputs[:4],
    'rotor_speeds': lambda t, x, r, p, c: p.rotor_speeds,  # applied (behind it with a lag)
    'rotor_command': lambda t, x, r, p, c: p.rotor_command,  # clipped to [0, w_max]
    'gains': lambda t, x, r, p, c: c.gains(),
    'gain_ends': lambda t, x, r, p, c: c.gains(),
    'surfaces': lambda t, x, r, p, c: c.surfaces,
    'errors': lambda t, x, r, p, c: c.errors,
    'demand': lambda t, x, r, p, c: c.demand,
    'disturbance': lambda t, x, r, p, c: p.disturbance(),
    'adaptive': lambda t, x, r, p, c: c.adaptive_states(),
}
_SCALAR_KEYS = ('t', 'yaw', 'yaw_ref')
# Logged at the first and the last sample only (what a summary of the adaptation reads).
_ENDS_KEYS = ('gain_ends',)


class _Recorder:
    """
    Collects one row per control sample into arrays over the samples.

    One world: every row is extended onto one flat list per key (reshaped at the
    end: far cheaper than a list of rows). A batch: each key's array (samples,
    columns, worlds) is allocated at the first row and written column by column
    (eight times cheaper than stacking a list of rows, and no second copy). A key
    of ``_ENDS_KEYS`` keeps only its first and last rows.
    """

    def __init__(self, keys, batched: bool, samples: int):
        self.batched, self.samples, self.sample = batched, samples, 0
        self.rows: Dict[str, List] = {k: [] for k in keys}
        self.data: Dict[str, np.ndarray] = {}
        self.every = [(k, _COLUMNS[k]) for k in keys if k not in _ENDS_KEYS]
        self.ends = [(k, _COLUMNS[k]) for k in keys if k in _ENDS_KEYS]

    def add(self, t, x, ref_row, plant, controller):
        k = self.sample
        self.sample = k + 1
        for key, column in self.every:
            self._put(key, k, column(t, x, ref_row, plant, controller))
        if self.ends and k in (0, self.samples - 1):
            rows = [i for i, hit in ((0, k == 0), (1, k == self.samples - 1)) if hit]
            for key, column in self.ends:
                row = column(t, x, ref_row, plant, controller)
                for index in rows:  # both when the flight is one sample long
                    self._put(key, index, row)

    def _put(self, key, index, row):
        if not self.batched:
            self.rows[key].extend(row)
            return
        data = self.data.get(key)
        if data is None:
            rows = 2 if key in _ENDS_KEYS else self.samples
            data = self.data[key] = np.empty((rows,) + np.asarray(row, dtype=float).shape)
        out = data[index]
        for j, value in enumerate(row):
            out[j] = value

    def arrays(self) -> Dict[str, np.ndarray]:
        out = {}
        for key, rows in self.rows.items():
            if self.batched:
                data = self.data[key]
            else:
                count = 2 if key in _ENDS_KEYS else self.samples
                data = np.asarray(rows, dtype=float).reshape(count, -1)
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
    return Reference(tuple(row[0:3]), tuple(row[3:6]), tuple(row[6:9]), row[9], row[10],
                     row[11]), row


def _fly(scenarios: Sequence[Scenario], batched: bool,
         keys: Optional[Sequence[str]]) -> Dict[str, np.ndarray]:
    sim = _check_batch(scenarios)
    if batched:
        plant = Quadrotor([s.vehicle for s in scenarios], sim, [s.disturbance for s in scenarios],
                          [s.sim.motor_time_constant for s in scenarios])
        controller = make_controller([s.vehicle for s in scenarios],
                                     [s.controller for s in scenarios],
                                     [s.tuning for s in scenarios], sim.control_period)
    else:
        s = scenarios[0]
        plant = Quadrotor(s.vehicle, sim, s.disturbance)
        controller = make_controller(s.vehicle, s.controller, s.tuning, sim.control_period)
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
        keys = tuple(k for k in keys if k not in ('gains', 'gain_ends'))
    if not getattr(controller, 'adaptive_states', tuple)():
        keys = tuple(k for k in keys if k != 'adaptive')
    log = _Recorder(keys, batched, samples)
    if sim.start == 'on_path':
        plant.start_on(_reference_columns(trajectories, kinds, 0.0, worlds)[0])
    for k in range(samples):
        t = k * period
        ref, ref_row = _reference_columns(trajectories, kinds, t, worlds)
        # Floats: math.sin(inf) raises where numpy gives nan (a batch flies on).
        try:
            speeds = controller.compute(plant.measure(), ref)
        except Exception as error:  # noqa: B902 - a controller's failure, said in one line
            if isinstance(error, (ValueError, OverflowError)) and not batched and not all(
                    math.isfinite(v) for v in plant.state):
                raise FlightDiverged.at(scenarios[0], t) from None
            raise ControllerFailed.of(scenarios[0].controller.kind, t, error) from error
        try:
            plant.command(speeds)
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
    arrays = log.arrays()
    arrays['final_state'] = np.asarray(plant.state, dtype=float)
    return arrays


def fly(scenario: Scenario, keys: Optional[Sequence[str]] = None) -> Dict[str, np.ndarray]:
    """Fly one scenario; return its log (arrays over control samples)."""
    return _fly([scenario], False, keys)


def fly_groups(scenarios: Sequence[Scenario], keys: Optional[Sequence[str]] = None
               ) -> List[Tuple[List[int], Dict[str, np.ndarray]]]:
    """
    Fly many scenarios at once as arrays, one batch per controller class.

    Return (indices into ``scenarios``, the batch's log) per batch; in a batch's
    log the worlds are the last axis (``t`` is shared). A controller without the
    batched form (``BATCHED`` false) is flown world by world, each a batch of one.
    """
    groups: Dict[type, List[int]] = {}
    for i, s in enumerate(scenarios):
        groups.setdefault(CONTROLLERS[s.controller.kind].cls, []).append(i)
    out = []
    for cls, indices in groups.items():
        if cls.BATCHED:
            out.append((indices, _fly([scenarios[i] for i in indices], True, keys)))
            continue
        for i in indices:
            log = _fly([scenarios[i]], False, keys)
            out.append(([i], {k: v if k == 't' else v[..., None] for k, v in log.items()}))
    return out


def fly_batch(scenarios: Sequence[Scenario],
              keys: Optional[Sequence[str]] = None) -> List[Dict[str, np.ndarray]]:
    """
    Fly many scenarios at once as arrays; return one log per scenario.

    The worlds must share their sim parameters but the rotor lag; worlds of
    different controller classes (PID, SMC, ISMC-A) are flown as separate batches.
    The logs equal those of :func:`fly`, world by world.
    """
    logs: List[Optional[Dict[str, np.ndarray]]] = [None] * len(scenarios)
    for indices, arrays in fly_groups(scenarios, keys):
        for i, world_log in zip(indices, _split(arrays, len(indices))):
            logs[i] = world_log
    return logs  # type: ignore[return-value]


def _split(arrays: Dict[str, np.ndarray], worlds: int) -> List[Dict[str, np.ndarray]]:
    """Cut a batched log (worlds on the last axis) into per-world logs."""
    return [{key: value if key == 't' else value[..., i] for key, value in arrays.items()}
            for i in range(worlds)]
