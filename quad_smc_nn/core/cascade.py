"""
What every cascaded controller shares: telemetry layout, command filter, desired angles, mixer.

:class:`CascadedController` holds the nominal model, the tilt-limited desired
angles, their second-order command filter and the mixer; SMC, SMC-NN, PID
(:mod:`quad_smc_nn.core.controllers`) and the integral SMC
(:mod:`quad_smc_nn.core.ismc`) build on it.
"""

import math
from typing import Dict, Mapping, NamedTuple, Sequence, Tuple

import numpy as np
from quad_smc_nn.core.model import Coefficients, unmix, unmix_attitude_priority
from quad_smc_nn.core.ops import ARRAY, is_batch, SCALAR


# The telemetry's labelled layout (SPEC 9): sections in this order, each its names.
GAIN_NAMES = ('eps_z', 'eps_phi', 'eps_theta', 'eps_psi', 'w_z', 'w_phi', 'w_theta', 'w_psi')
SURFACE_NAMES = ('s_z', 's_phi', 's_theta', 's_psi', 's_x', 's_y')
ERROR_NAMES = ('e_z', 'e_phi', 'e_theta', 'e_psi', 'e_x', 'e_y')
DEMAND_NAMES = ('u1', 'u2', 'u3', 'u4')
ATTITUDE_NAMES = ('phi_d', 'theta_d', 'phi_c', 'theta_c')
# Adaptive states beyond eps and w (ismc_adaptive): disturbance estimates, position eps, and
# whether the last sample was saturated (adaptation frozen).
ADAPTIVE_NAMES = ('d_z', 'd_x', 'd_y', 'eps_x', 'eps_y', 'saturated')
TELEMETRY_SECTIONS = (('gains', GAIN_NAMES), ('surfaces', SURFACE_NAMES),
                      ('errors', ERROR_NAMES), ('demand', DEMAND_NAMES),
                      ('attitude', ATTITUDE_NAMES), ('adaptive', ADAPTIVE_NAMES))
COS_FLOOR = 0.1  # keeps m/(cos phi cos theta) finite if the vehicle is tipped over


def telemetry_labels(telemetry: Mapping[str, Sequence[float]]) -> Tuple[str, ...]:
    """Return the field names of a telemetry dict, ``stamp`` first (empty sections skipped)."""
    names = ['stamp']
    for section, labels in TELEMETRY_SECTIONS:
        if len(telemetry.get(section, ())):
            names.extend(labels)
    return tuple(names)


def _expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring of a Taylor series (small matrices)."""
    norm = np.abs(a).sum(axis=1).max()
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = a / (2.0 ** squarings)
    result, term = np.eye(len(a)), np.eye(len(a))
    for k in range(1, 20):
        term = term @ scaled / k
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


class CommandFilter:
    """
    Second-order filter c'' = wn^2 (d - c) - 2 zeta wn c' with exact zero-order hold.

    :meth:`output` gives (c, c', c'') for the held input d at the current state;
    :meth:`advance` then moves the state one sample on (SPEC 6).
    """

    def __init__(self, omega: float, zeta: float, period: float, zero):
        self.omega, self.zeta = omega, zeta
        augmented = np.zeros((3, 3))
        augmented[0, 1] = 1.0
        augmented[1] = (-omega ** 2, -2.0 * zeta * omega, omega ** 2)
        phi = _expm(augmented * period)
        self._phi = phi[:2, :2].tolist()
        self._gamma = phi[:2, 2].tolist()
        self.value, self.rate = zero, zero

    def output(self, target):
        """Return (c, c', c'') for the input ``target``."""
        acc = self.omega ** 2 * (target - self.value) - 2.0 * self.zeta * self.omega * self.rate
        return self.value, self.rate, acc

    def advance(self, target):
        """Advance one sample with ``target`` held."""
        (p00, p01), (p10, p11) = self._phi
        g0, g1 = self._gamma
        self.value, self.rate = (p00 * self.value + p01 * self.rate + g0 * target,
                                 p10 * self.value + p11 * self.rate + g1 * target)


class Registered(NamedTuple):
    """
    One controller of the registry: its class, its label in tables and its meaning.

    What a package's entry point in ``quad_smc_nn.controllers`` names
    (:mod:`quad_smc_nn.core.plugins`); a plugin imports it and its base from here.
    """

    cls: type
    label: str
    doc: str

    @property
    def group(self) -> type:
        """Return the class of its own parameter group."""
        return self.cls.Params


class CascadedController:
    """What SMC and PID share: nominal model, desired angles, filter, mixer."""

    kind = ''
    Params: type = type(None)  # the class of its own parameter group (a ParamGroup)
    BATCHED = True  # it has the batched form (arrays, a world each); False: world by world
    # Kept across a retune (retuned): these attributes whole, and each element i of a
    # RESTARTS attribute unless the tuning field RESTARTS[attribute][i] changed.
    CARRIES: Tuple[str, ...] = ('roll_filter', 'pitch_filter', 'omega_bar')
    RESTARTS: Mapping[str, Tuple[str, ...]] = {}

    def __init__(self, vehicle, params, tuning, period: float):
        self.batched = is_batch(vehicle)
        vehicles = list(vehicle) if self.batched else [vehicle]
        params, tuning = ([p] * len(vehicles) if not is_batch(p) else list(p)
                          for p in (params, tuning))
        self.vehicles, self.params, self.tuning = vehicles, params, tuning
        if len(self.params) != len(vehicles) or len(self.tuning) != len(vehicles):
            raise ValueError('one controller parameter set per vehicle is needed')
        wrong = [t for t in self.tuning if type(t) is not self.Params]
        if wrong:
            raise ValueError(f'{type(self).__name__} takes its {self.Params.__name__}, got '
                             f'{type(wrong[0]).__name__}')
        self.worlds, self.period = len(vehicles), period
        self.ops = ARRAY if self.batched else SCALAR
        self.model = Coefficients.stack(vehicles) if self.batched else Coefficients.of(vehicles[0])
        self.column = self.ops.column
        self.mass = self.column([v.mass for v in vehicles])
        self.thrust_min = self.column(
            [p.thrust_floor * v.mass * v.gravity for p, v in zip(self.params, vehicles)])
        self.thrust_max = self.column(
            [4.0 * v.thrust_coefficient * v.rotor_speed_max ** 2 for v in vehicles])
        self.tilt = self.column([math.radians(p.tilt_limit) for p in self.params])
        first = self.params[0]
        if any((p.filter_omega, p.filter_zeta) != (first.filter_omega, first.filter_zeta)
               for p in self.params):
            raise ValueError('the batched command filter needs one filter_omega and filter_zeta')
        self._filter_args = (first.filter_omega, first.filter_zeta, period)
        if any(p.mixer != first.mixer for p in self.params):
            raise ValueError('a batch needs one controller.mixer')
        self.priority = first.mixer == 'attitude_priority'
        self.reset()

    def retuned(self, params, tuning) -> 'CascadedController':
        """Return this controller with new parameters, carrying what the class declares."""
        new = type(self)(self.vehicles if self.batched else self.vehicles[0], params, tuning,
                         self.period)
        for name in self.CARRIES:
            setattr(new, name, getattr(self, name))
        for name, fields_ in self.RESTARTS.items():  # per world: kept where f is unchanged
            setattr(new, name, tuple(
                self.ops.where(self.column([getattr(a, f) == getattr(b, f) for a, b in zip(
                    self.tuning, new.tuning)]), old, fresh)
                for f, old, fresh in zip(fields_, getattr(self, name), getattr(new, name),
                                         strict=True)))
        return new

    def reset(self):
        """Return to the initial gains and filter states."""
        zero = np.zeros(self.worlds) if self.batched else 0.0
        self.zero = zero
        self.roll_filter = CommandFilter(*self._filter_args, zero)
        self.pitch_filter = CommandFilter(*self._filter_args, zero)
        self.omega_bar = zero
        self.errors = (zero,) * len(ERROR_NAMES)
        self.surfaces = (zero,) * len(SURFACE_NAMES)
        self.demand = (zero,) * 4
        self.attitude = (zero,) * 4

    def desired_angles(self, ux, uy, psi):
        """Desired roll and pitch from the virtual inputs Ux, Uy (SPEC 6), tilt-limited."""
        ops = self.ops
        sin_psi, cos_psi = ops.sin(psi), ops.cos(psi)
        phi_d = ops.clip(ops.asin(ops.clip(ux * sin_psi - uy * cos_psi, -1.0, 1.0)),
                         -self.tilt, self.tilt)
        ratio = (ux * cos_psi + uy * sin_psi) / ops.cos(phi_d)
        theta_d = ops.clip(ops.asin(ops.clip(ratio, -1.0, 1.0)), -self.tilt, self.tilt)
        return phi_d, theta_d

    def filtered_angles(self, phi_d, theta_d):
        """Return the filtered (c, c', c'') of roll and pitch, and step the filters."""
        roll = self.roll_filter.output(phi_d)
        pitch = self.pitch_filter.output(theta_d)
        self.roll_filter.advance(phi_d)
        self.pitch_filter.advance(theta_d)
        self.attitude = (phi_d, theta_d, roll[0], pitch[0])
        return roll, pitch

    def rotor_command(self, u1, u2, u3, u4):
        """Mix the demanded U into rotor speeds; remember Omega_bar for the next sample."""
        self.demand = (u1, u2, u3, u4)
        thrust = self.ops.clip(u1, 0.0, self.thrust_max)
        if self.priority:
            speeds = unmix_attitude_priority(thrust, u2, u3, u4, self.model, self.ops)[0]
        else:
            speeds = unmix(thrust, u2, u3, u4, self.model, self.ops)
        self.omega_bar = speeds[0] - speeds[1] + speeds[2] - speeds[3]
        return speeds

    def gains(self):
        """Return the current adaptive gains in GAIN_NAMES order (empty when none)."""
        return ()

    def adaptive_states(self):
        """Return the adaptive states in ADAPTIVE_NAMES order (empty when none)."""
        return ()

    def telemetry(self) -> Dict[str, tuple]:
        """Return the labelled internals of the last sample."""
        return {'gains': self.gains(), 'surfaces': self.surfaces, 'errors': self.errors,
                'demand': self.demand, 'attitude': self.attitude,
                'adaptive': self.adaptive_states()}
