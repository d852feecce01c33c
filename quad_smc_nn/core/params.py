"""
How a tunable is declared (``spec``, ``ParamGroup``) and the groups of the model and the flight.

Each parameter is written once, with its default, unit, range and meaning (SPEC
sections 5-7): here the vehicle, the simulation, the disturbances, the reference and
the flight check; each controller declares its own group beside its law
(:mod:`quad_smc_nn.core.controllers`, :mod:`quad_smc_nn.core.ismc`). The offline
simulator, the ROS parameter declarations, the YAML files in ``config/`` and the
command lines all read from these tables.
"""

from dataclasses import dataclass, field, fields, replace
import math
from typing import Any, Dict, Mapping, Optional, Tuple

from quad_smc_nn.core.plugins import CONTROLLERS_GROUP, first_line, origin
from quad_smc_nn.core.trajectories import PLUGIN_PROBLEMS, TRAJECTORIES
from quad_smc_nn.core.vehicles import PRESET, PRESETS


def spec(default, unit: str, doc: str, minimum: Optional[float] = None,
         maximum: Optional[float] = None, choices: Optional[Tuple[str, ...]] = None):
    """Declare one parameter: default, unit, one-line meaning and inclusive range."""
    return field(default=default, metadata={
        'unit': unit, 'doc': doc, 'min': minimum, 'max': maximum, 'choices': choices})


class ParameterError(ValueError):
    """A parameter value outside its declared type or range."""


class FlightDiverged(ArithmeticError):
    """A one-world flight whose state stopped being finite (one line for the user)."""

    @classmethod
    def at(cls, scenario, t: float) -> 'FlightDiverged':
        """Return the error of ``scenario`` (a Scenario) diverging after sim time t."""
        return cls.after(t, scenario.name)

    @classmethod
    def after(cls, t: float, name: str = '') -> 'FlightDiverged':
        """Return the error of a flight (named ``name``, if any) diverging after sim time t."""
        return cls(f'{name}: ' * bool(name) + 'the flight diverged (its state is no longer '
                   f'finite) after t = {t:.3f} s')


class ControllerFailed(RuntimeError):
    """A controller that raised in flight (one line: it, its package, when and the cause)."""

    @classmethod
    def of(cls, kind: str, t: float, error: BaseException) -> 'ControllerFailed':
        """Return the error of controller ``kind`` raising ``error`` at sim time t."""
        return cls(f'controller {kind!r} (package {origin(CONTROLLERS_GROUP, kind)}) raised at '
                   f't = {t:.3f} s: {first_line(error)}')


def short(value: Any, limit: int = 60) -> str:
    """Return repr(value) on one line, cut to ``limit`` characters (for error messages)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + '...'


def check_value(group: str, name: str, meta: Mapping[str, Any], default: Any, value: Any):
    """Return ``value`` coerced to the type of ``default``, or raise ParameterError."""
    where = f'{group}.{name}' if group else name
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise ParameterError(f'{where}: expected a list of strings, got {short(value)}')
        return tuple(value)
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParameterError(f'{where}: expected true or false, got {short(value)}')
        return value
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ParameterError(f'{where}: expected a string, got {short(value)}')
        if meta['choices'] and value not in meta['choices']:
            raise ParameterError(
                f'{where}: {short(value)} is not one of {", ".join(meta["choices"])}')
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f'{where}: expected a number, got {short(value)}')
    try:
        if isinstance(default, int) and not float(value).is_integer():
            raise ParameterError(f'{where}: expected an integer, got {short(value)}')
        number = type(default)(value)
    except OverflowError:
        raise ParameterError(f'{where}: {short(value)} is out of range') from None
    if not math.isfinite(number):
        raise ParameterError(f'{where}: must be finite, got {short(value)}')
    unit = f' {meta["unit"]}' if meta['unit'] else ''
    if meta['min'] is not None and number < meta['min']:
        raise ParameterError(f'{where}: {short(value)} is below the minimum {meta["min"]}{unit}')
    if meta['max'] is not None and number > meta['max']:
        raise ParameterError(f'{where}: {short(value)} is above the maximum {meta["max"]}{unit}')
    return number


class ParamGroup:
    """Mixin for the frozen dataclasses below: validation, updates and export."""

    GROUP = ''
    RENAMED: Mapping[str, str] = {}  # an old name -> the full name it is now (refused)

    def __post_init__(self):
        for f in fields(self):
            value = check_value(self.GROUP, f.name, f.metadata, f.default, getattr(self, f.name))
            object.__setattr__(self, f.name, value)
        self.check()

    def check(self):
        """Cross-parameter checks; raise ParameterError."""

    def updated(self, **changes):
        """Return a validated copy with ``changes``; unknown names are an error."""
        known = {f.name for f in fields(self)}
        moved = sorted(set(changes) & set(self.RENAMED))
        if moved:
            raise ParameterError(f'{self.GROUP}.{moved[0]} is now {self.RENAMED[moved[0]]} '
                                 '(a group of parameters per controller)')
        unknown = sorted(set(changes) - known)
        if unknown:
            raise ParameterError(f'{self.GROUP}: unknown parameter {short(unknown[0])} '
                                 f'(known: {", ".join(sorted(known))})')
        return replace(self, **changes)

    @classmethod
    def from_mapping(cls, values: Optional[Mapping[str, Any]] = None):
        """Build from a mapping of overrides (for example a YAML section)."""
        if values is not None and not isinstance(values, Mapping):
            raise ParameterError(f'{cls.GROUP}: expected a mapping of parameters, got '
                                 f'{short(values)}')
        names = [k for k in (values or {}) if not isinstance(k, str)]
        if names:
            raise ParameterError(f'{cls.GROUP}: unknown parameter {short(names[0])}')
        return cls().updated(**dict(values or {}))

    def as_dict(self) -> Dict[str, Any]:
        """Return the parameter values as a plain dict."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def describe(cls):
        """Yield (name, default, unit, min, max, choices, doc) for documentation."""
        for f in fields(cls):
            m = f.metadata
            yield f.name, f.default, m['unit'], m['min'], m['max'], m['choices'], m['doc']


@dataclass(frozen=True)
class VehicleParams(ParamGroup):
    """Airframe of the paper's Table 1, plus the chosen Kd and rotor limit (SPEC 5)."""

    GROUP = 'vehicle'
    preset: str = spec(PRESET, '', 'the airframe whose values (vehicle group, rotor lag, '
                       'shipped smc gains) are the defaults; values given override them: '
                       + ', '.join(f'{k} ({p.doc})' for k, p in PRESETS.items()),
                       choices=tuple(PRESETS))
    mass: float = spec(2.0, 'kg', 'vehicle mass m', 0.01, 100.0)
    arm_length: float = spec(0.45, 'm', 'arm length d', 0.01, 5.0)
    thrust_coefficient: float = spec(7.73e-6, 'N s^2', 'rotor lift coefficient Kp = b', 1e-9, 1e-2)
    drag_coefficient: float = spec(1.275e-7, 'N m s^2', 'rotor drag coefficient Kd', 1e-11, 1e-3)
    ixx: float = spec(0.0119, 'kg m^2', 'inertia Ix', 1e-5, 10.0)
    iyy: float = spec(0.0119, 'kg m^2', 'inertia Iy', 1e-5, 10.0)
    izz: float = spec(0.0223, 'kg m^2', 'inertia Iz', 1e-5, 10.0)
    kfax: float = spec(5.567e-4, 'N s/rad', 'aerodynamic friction about x', 0.0, 1.0)
    kfay: float = spec(5.567e-4, 'N s/rad', 'aerodynamic friction about y', 0.0, 1.0)
    kfaz: float = spec(6.354e-4, 'N s/rad', 'aerodynamic friction about z', 0.0, 1.0)
    kftx: float = spec(5.567e-4, 'N s/m', 'translational drag along x', 0.0, 10.0)
    kfty: float = spec(5.567e-4, 'N s/m', 'translational drag along y', 0.0, 10.0)
    kftz: float = spec(6.354e-4, 'N s/m', 'translational drag along z', 0.0, 10.0)
    rotor_inertia: float = spec(8.5e-4, 'kg m^2', 'rotor inertia Jr', 0.0, 1.0)
    gravity: float = spec(9.81, 'm/s^2', 'gravitational acceleration g', 1.0, 30.0)
    thrust_to_weight: float = spec(2.0, '', 'maximum thrust over weight; sets w_max', 1.05, 20.0)

    @property
    def hover_speed(self) -> float:
        """Rotor speed at which four rotors carry the weight (rad/s)."""
        return math.sqrt(self.mass * self.gravity / (4.0 * self.thrust_coefficient))

    @property
    def rotor_speed_max(self) -> float:
        """Rotor speed limit w_max = sqrt(thrust/weight) * hover speed (rad/s)."""
        return math.sqrt(self.thrust_to_weight) * self.hover_speed

    def scaled(self, mass: float = 1.0, inertia: float = 1.0) -> 'VehicleParams':
        """Return this airframe with mass and inertias multiplied (for mismatch)."""
        return self.updated(mass=self.mass * mass, ixx=self.ixx * inertia,
                            iyy=self.iyy * inertia, izz=self.izz * inertia)


@dataclass(frozen=True)
class SimParams(ParamGroup):
    """Integration and sampling (SPEC 4 and 9)."""

    GROUP = 'sim'
    physics_rate: float = spec(1000.0, 'Hz', 'RK4 physics rate', 10.0, 20000.0)
    control_rate: float = spec(250.0, 'Hz', 'control rate; must divide the physics rate',
                               1.0, 20000.0)
    duration: float = spec(60.0, 's', 'flight duration in sim time', 0.0, 36000.0)
    motor_time_constant: float = spec(0.0, 's', 'first-order rotor lag; 0 = none', 0.0, 1.0)
    ground: bool = spec(True, '', 'ground plane at z = 0 (the vehicle starts on it)')
    initial_z: float = spec(0.0, 'm', 'initial height (0 = resting on the ground)', 0.0, 1e4)
    start: str = spec('ground', '', 'ground: at rest at (0, 0, initial_z), rotors stopped (the '
                      "paper); on_path: at the reference's initial state, hovering",
                      choices=('ground', 'on_path'))

    def check(self):
        ratio = self.physics_rate / self.control_rate
        if ratio < 1.0 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
            raise ParameterError(
                f'sim.control_rate: {self.control_rate} Hz does not divide the physics rate '
                f'{self.physics_rate} Hz')

    @property
    def steps_per_control(self) -> int:
        """Physics steps per control period."""
        return int(round(self.physics_rate / self.control_rate))

    @property
    def physics_step(self) -> float:
        """Physics step (s)."""
        return 1.0 / self.physics_rate

    @property
    def control_period(self) -> float:
        """Control period (s), an exact multiple of the physics step."""
        return self.steps_per_control / self.physics_rate


@dataclass(frozen=True)
class DisturbanceParams(ParamGroup):
    """The paper's eqs. 33-34 and the stronger, physical disturbances (SPEC 7)."""

    GROUP = 'disturbance'
    gain_a: float = spec(0.0, '1/s^2', 'A in fs1 = A x1 sin t (z channel)', -100.0, 100.0)
    gain_b: float = spec(0.0, '1/s^2', 'B in fs2 = B x1 cos t (roll channel)', -100.0, 100.0)
    gain_c: float = spec(0.0, '1/s^2', 'C in fs3 = C x5 cos 2t (pitch channel)', -100.0, 100.0)
    gain_d: float = spec(0.0, '1/s^2', 'D in fs4 = D x3 sin 2t (yaw channel)', -100.0, 100.0)
    wind_x: float = spec(0.0, 'N', 'constant wind force along world x', -100.0, 100.0)
    wind_y: float = spec(0.0, 'N', 'constant wind force along world y', -100.0, 100.0)
    wind_z: float = spec(0.0, 'N', 'constant wind force along world z', -100.0, 100.0)
    gust_std: float = spec(0.0, 'N', 'gust force standard deviation per axis', 0.0, 100.0)
    gust_time_constant: float = spec(1.0, 's', 'gust correlation time (Gauss-Markov)', 0.01, 100.0)
    payload_mass: float = spec(0.0, 'kg', 'mass added to the plant at payload_time', 0.0, 50.0)
    payload_time: float = spec(20.0, 's', 'sim time of the payload step', 0.0, 36000.0)
    mass_mismatch: float = spec(0.0, '', 'plant mass = nominal * (1 + this)', -0.9, 5.0)
    inertia_mismatch: float = spec(0.0, '', 'plant inertias = nominal * (1 + this)', -0.9, 5.0)
    noise_position: float = spec(0.0, 'm', 'std of noise on the measured position', 0.0, 10.0)
    noise_velocity: float = spec(0.0, 'm/s', 'std of noise on the measured velocity', 0.0, 10.0)
    noise_angle: float = spec(0.0, 'rad', 'std of noise on the measured angles', 0.0, 1.0)
    noise_rate: float = spec(0.0, 'rad/s', 'std of noise on the measured body rates', 0.0, 10.0)
    seed: int = spec(0, '', 'seed of the gust and noise generators', 0, 2**31 - 1)

    @classmethod
    def paper(cls, gain: float = 0.8) -> 'DisturbanceParams':
        """Return the paper's time-varying disturbance with A = B = C = D = gain."""
        return cls(gain_a=gain, gain_b=gain, gain_c=gain, gain_d=gain)

    @property
    def has_noise(self) -> bool:
        """Whether any measurement noise is on."""
        return any(v > 0.0 for v in (self.noise_position, self.noise_velocity,
                                     self.noise_angle, self.noise_rate))


TRAJECTORY_KINDS = tuple(TRAJECTORIES)  # the registry's


MIN_TAKEOFF_BLEND = 1e-3  # s: the shortest take-off blend (0 is none)


@dataclass(frozen=True)
class TrajectoryParams(ParamGroup):
    """Which reference to fly (Table 3), and the hover point."""

    GROUP = 'trajectory'
    kind: str = spec('circle', '', 'reference: ' + ', '.join(TRAJECTORY_KINDS) + ' (Table 3, '
                     'a hover point and any from other packages)', choices=TRAJECTORY_KINDS)
    hover_x: float = spec(0.0, 'm', 'hover point x', -1e4, 1e4)
    hover_y: float = spec(0.0, 'm', 'hover point y', -1e4, 1e4)
    hover_z: float = spec(1.0, 'm', 'hover point z', 0.0, 1e4)
    hover_yaw: float = spec(0.0, 'rad', 'hover yaw', -math.pi, math.pi)
    time_offset: float = spec(0.0, 's', 'reference time = sim time + this', -1e4, 1e4)
    takeoff_blend: float = spec(0.0, 's', 'smooth take-off: blend from rest at the origin into '
                                'the reference over this long (quintic), at least 0.001 s; '
                                '0 = the paper (none)', 0.0, 1e3)

    def __post_init__(self):
        if isinstance(self.kind, str) and self.kind in PLUGIN_PROBLEMS:  # asked for by name
            raise ParameterError(f'trajectory.kind: {PLUGIN_PROBLEMS[self.kind]}')
        super().__post_init__()

    def check(self):
        # The blend's second derivative divides by its duration squared: a positive one
        # below a millisecond (shorter than any control period) is a typo, and under
        # about 1e-154 s it even makes that square zero.
        if 0.0 < self.takeoff_blend < MIN_TAKEOFF_BLEND:
            raise ParameterError(f'trajectory.takeoff_blend: {short(self.takeoff_blend)} s is '
                                 f'shorter than {MIN_TAKEOFF_BLEND} s; give 0 (no blend) or at '
                                 f'least {MIN_TAKEOFF_BLEND}')


@dataclass(frozen=True)
class CheckParams(ParamGroup):
    """When a flight counts as failed (quad_smc_nn.core.flight_check), judged on the bag."""

    GROUP = 'check'
    enabled: bool = spec(True, '', 'judge the flight: a fall or a lost vehicle fails the run')
    airborne_height: float = spec(0.5, 'm', 'the vehicle has flown once above this height',
                                  0.0, 1e4)
    ground_height: float = spec(0.05, 'm', 'below this height the vehicle is on the ground',
                                0.0, 100.0)
    ground_time: float = spec(0.5, 's', 'on the ground this long after it had flown: it fell',
                              0.0, 3600.0)
    transient: float = spec(10.0, 's', 'the tracking rule starts after this (the take-off)',
                            0.0, 36000.0)
    error_bound: float = spec(1.0, 'm', '3D error above this ...', 0.0, 1e4)
    error_time: float = spec(2.0, 's', '... for this long without a break: the vehicle is lost',
                             0.0, 3600.0)


def markdown_table(group) -> str:
    """Return a Markdown table of a parameter group (name, default, unit, range, meaning)."""
    lines = ['| parameter | default | unit | range | meaning |', '|---|---|---|---|---|']
    for name, default, unit, lo, hi, choices, doc in group.describe():
        if choices:
            span = ', '.join(choices)
        elif lo is None and hi is None:
            span = '-'
        elif isinstance(default, int) and not isinstance(default, bool):
            span = f'[{lo}, {hi}]'
        else:
            span = f'[{lo:g}, {hi:g}]'
        value = str(default).lower() if isinstance(default, bool) else f'{default:g}' if (
            isinstance(default, float)) else (repr(list(default)) if isinstance(default, tuple)
                                              else str(default) or "''")
        full = f'{group.GROUP}.{name}' if group.GROUP else name
        lines.append(f'| `{full}` | {value} | {unit or "-"} | {span} | {doc} |')
    return '\n'.join(lines)
