"""
SMC, SMC-NN (SPEC 6, eqs. 21-32) and a cascaded PID baseline, their groups, and the registry.

Contract shared by every controller (tested for each entry of :data:`CONTROLLERS`):
the class is built with ``(vehicle, params, tuning, period)``, where ``params`` is
the common :class:`ControllerParams` and ``tuning`` its own group (its ``Params``,
a :class:`quad_smc_nn.core.params.ParamGroup` named by ``Params.GROUP``: ``smc``,
``pid``, ``ismc``); ``compute(state, reference)`` takes the measured 12-state and a
:class:`quad_smc_nn.core.trajectories.Reference` once per control period and
returns the four rotor speed commands (rad/s) within [0, w_max]; ``telemetry()``
returns the labelled internals (gains, surfaces, errors, demanded U) of that
sample; ``retuned(params, tuning)`` returns the controller with new parameters
that carries over only what the class declares (``CARRIES``, ``RESTARTS``). A
controller is one world (floats) or a batch (arrays), like the plant: one
parameter set, or a sequence of them (one per world).
"""

from dataclasses import dataclass
from typing import Callable, Dict, Optional, Tuple

import numpy as np
from quad_smc_nn.core.cascade import (  # noqa: F401 (re-exported: the layout and the base)
    _expm, ADAPTIVE_NAMES, ATTITUDE_NAMES, CascadedController, CommandFilter, COS_FLOOR,
    DEMAND_NAMES, ERROR_NAMES, GAIN_NAMES, Registered, SURFACE_NAMES, telemetry_labels,
    TELEMETRY_SECTIONS)
from quad_smc_nn.core.ismc import IntegralSlidingModeController, IsmcParams
from quad_smc_nn.core.ops import is_batch, wrap_angle
from quad_smc_nn.core.params import ParameterError, ParamGroup, spec
from quad_smc_nn.core.plugins import CONTROLLERS_GROUP, load as load_plugins

ADAPTATION_MODES = ('per_sample', 'continuous')
MIXERS = ('clip', 'attitude_priority')


@dataclass(frozen=True)
class SmcParams(ParamGroup):
    """SMC and SMC-NN: surfaces, switching gains and the adaptation law (Table 2, SPEC 5-6)."""

    GROUP = 'smc'
    adaptation: str = spec('per_sample', '', 'SMC-NN law: per control sample or continuous',
                           choices=ADAPTATION_MODES)
    eps_z: float = spec(1.0, '', 'initial switching gain eps1 (altitude)', 0.0, 1e3)
    eps_phi: float = spec(2.0, '', 'initial switching gain eps2 (roll)', 0.0, 1e3)
    eps_theta: float = spec(2.0, '', 'initial switching gain eps3 (pitch)', 0.0, 1e3)
    eps_psi: float = spec(2.0, '', 'initial switching gain eps4 (yaw)', 0.0, 1e3)
    w_z: float = spec(40.0, '1/s', 'initial surface slope w1 (altitude)', 0.0, 1e4)
    w_phi: float = spec(10.0, '1/s', 'initial surface slope w2 (roll)', 0.0, 1e4)
    w_theta: float = spec(10.0, '1/s', 'initial surface slope w3 (pitch)', 0.0, 1e4)
    w_psi: float = spec(15.0, '1/s', 'initial surface slope w4 (yaw)', 0.0, 1e4)
    eta_z: float = spec(0.01, '', 'learning rate eta1 (altitude)', 0.0, 10.0)
    eta_phi: float = spec(0.01, '', 'learning rate eta2 (roll)', 0.0, 10.0)
    eta_theta: float = spec(0.01, '', 'learning rate eta3 (pitch)', 0.0, 10.0)
    eta_psi: float = spec(0.01, '', 'learning rate eta4 (yaw)', 0.0, 10.0)
    eps_min: float = spec(0.1, '', 'lower projection bound of every eps', 0.0, 1e3)
    eps_max: float = spec(50.0, '', 'upper projection bound of every eps', 0.0, 1e4)
    w_min: float = spec(0.5, '1/s', 'lower projection bound of every w', 0.0, 1e4)
    w_max: float = spec(200.0, '1/s', 'upper projection bound of every w', 0.0, 1e5)
    k1: float = spec(10.0, '1/s', 'roll surface gain', 0.0, 1e4)
    k2: float = spec(10.0, '1/s', 'pitch surface gain', 0.0, 1e4)
    k3: float = spec(10.0, '1/s', 'yaw surface gain', 0.0, 1e4)
    k4: float = spec(2.0, '1/s', 'x surface gain', 0.0, 1e4)
    k5: float = spec(2.0, '1/s', 'y surface gain', 0.0, 1e4)
    k6: float = spec(5.0, '1/s', 'altitude surface gain', 0.0, 1e4)
    alpha_x: float = spec(1.0, '1/s', 'x surface slope alpha7', 0.0, 1e3)
    alpha_y: float = spec(1.0, '1/s', 'y surface slope alpha9', 0.0, 1e3)
    eps_position: float = spec(1.0, 'm/s^2', 'x and y switching gain', 0.0, 1e3)

    def check(self):
        if self.eps_min > self.eps_max:
            raise ParameterError(f'smc.eps_min: {self.eps_min} exceeds eps_max {self.eps_max}')
        if self.w_min > self.w_max:
            raise ParameterError(f'smc.w_min: {self.w_min} exceeds w_max {self.w_max}')

    @property
    def initial_eps(self) -> Tuple[float, float, float, float]:
        """Return the initial switching gains (z, phi, theta, psi)."""
        return (self.eps_z, self.eps_phi, self.eps_theta, self.eps_psi)

    @property
    def initial_w(self) -> Tuple[float, float, float, float]:
        """Return the initial surface slopes (z, phi, theta, psi)."""
        return (self.w_z, self.w_phi, self.w_theta, self.w_psi)

    @property
    def eta(self) -> Tuple[float, float, float, float]:
        """Return the learning rates (z, phi, theta, psi)."""
        return (self.eta_z, self.eta_phi, self.eta_theta, self.eta_psi)


@dataclass(frozen=True)
class PidParams(ParamGroup):
    """The PID baseline: PID on position, PD on attitude and yaw."""

    GROUP = 'pid'
    position_kp: float = spec(10.0, '1/s^2', 'position proportional gain', 0.0, 1e3)
    position_ki: float = spec(2.0, '1/s^3', 'position integral gain', 0.0, 1e3)
    position_kd: float = spec(6.0, '1/s', 'position derivative gain', 0.0, 1e3)
    attitude_kp: float = spec(400.0, '1/s^2', 'attitude and yaw proportional gain', 0.0, 1e5)
    attitude_kd: float = spec(40.0, '1/s', 'attitude and yaw derivative gain', 0.0, 1e4)
    integral_limit: float = spec(2.0, 'm s', 'position integrator clamp', 0.0, 1e3)


class SlidingModeController(CascadedController):
    """
    SMC with sign() and frozen gains, or SMC-NN with tanh() and adaptive eps, w.

    Per world, ``kind`` is 'smc' or 'smc_nn'; a batch may mix both.
    """

    kind = 'smc'
    Params = SmcParams
    # Across a retune the adapted eps and w are kept, each one restarting from its new
    # initial value when that value changed.
    RESTARTS = {'eps': ('eps_z', 'eps_phi', 'eps_theta', 'eps_psi'),
                'slope': ('w_z', 'w_phi', 'w_theta', 'w_psi')}

    def reset(self):
        super().reset()
        col = self.column
        kinds = [c.kind for c in self.params]
        p = self.tuning
        self.smooth = col([k == 'smc_nn' for k in kinds])
        self.adaptive = 'smc_nn' in kinds
        eta_scale = [0.0 if k != 'smc_nn' else (
            1.0 if q.adaptation == 'per_sample' else self.period) for k, q in zip(kinds, p)]
        self.eta = tuple(col([e * s for e, s in zip(q_eta, eta_scale)])
                         for q_eta in zip(*(q.eta for q in p)))
        self.eps = tuple(col(v) for v in zip(*(q.initial_eps for q in p)))
        self.slope = tuple(col(v) for v in zip(*(q.initial_w for q in p)))
        self.eps_bounds = (col([q.eps_min for q in p]), col([q.eps_max for q in p]))
        self.w_bounds = (col([q.w_min for q in p]), col([q.w_max for q in p]))
        self.k = tuple(col([getattr(q, f'k{i}') for q in p]) for i in range(1, 7))
        self.alpha = (col([q.alpha_x for q in p]), col([q.alpha_y for q in p]))
        self.eps_position = col([q.eps_position for q in p])
        if not self.batched:
            self.sigma = self.ops.tanh if self.smooth else self.ops.sign
        elif self.smooth.all() or not self.smooth.any():
            self.sigma = np.tanh if self.smooth.all() else np.sign
        else:
            smooth = self.smooth.astype(bool)
            self.sigma = lambda s: np.where(smooth, np.tanh(s), np.sign(s))

    def gains(self):
        return self.eps + self.slope

    def compute(self, x, ref):
        """Return the rotor speeds for state x and reference ref (eqs. 21-24)."""
        ops, m, c, sig = self.ops, self.mass, self.model, self.sigma
        phi, p, theta, q, psi, r, px, vx, py, vy, pz, vz = x
        (xd, yd, zd), (vxd, vyd, vzd), (axd, ayd, azd) = ref[0], ref[1], ref[2]
        eps1, eps2, eps3, eps4 = self.eps
        w1, w2, w3, w4 = self.slope
        k1, k2, k3, k4, k5, k6 = self.k
        alpha_x, alpha_y = self.alpha
        inv_m = 1.0 / m
        # Altitude, eq. 24 with the descent-sign surface s = e' + w e.
        e1, e1_dot = zd - pz, vzd - vz
        s1 = e1_dot + w1 * e1
        g1 = m / ops.maximum(ops.cos(phi) * ops.cos(theta), COS_FLOOR)
        u1 = g1 * (eps1 * sig(s1) + k6 * s1 + c.kftz * inv_m * vz + azd + w1 * e1_dot
                   + c.gravity)
        # Position loop: virtual inputs Ux, Uy, then desired angles and their filter.
        thrust = ops.clip(u1, self.thrust_min, self.thrust_max)
        ex, ex_dot = xd - px, vxd - vx
        ey, ey_dot = yd - py, vyd - vy
        sx, sy = ex_dot + alpha_x * ex, ey_dot + alpha_y * ey
        ux = m / thrust * (self.eps_position * sig(sx) + k4 * sx + c.kftx * inv_m * vx + axd
                           + alpha_x * ex_dot)
        uy = m / thrust * (self.eps_position * sig(sy) + k5 * sy + c.kfty * inv_m * vy + ayd
                           + alpha_y * ey_dot)
        roll, pitch = self.filtered_angles(*self.desired_angles(ux, uy, psi))
        ob = self.omega_bar
        # Roll, pitch, yaw: eqs. 21-23.
        e2, e2_dot = roll[0] - phi, roll[1] - p
        s2 = e2_dot + w2 * e2
        u2 = (eps2 * sig(s2) + k1 * s2 - c.a1 * q * r - c.a2 * p * p - c.a3 * ob * q + roll[2]
              + w2 * e2_dot) / c.b1
        e3, e3_dot = pitch[0] - theta, pitch[1] - q
        s3 = e3_dot + w3 * e3
        u3 = (eps3 * sig(s3) + k2 * s3 - c.a4 * p * r - c.a5 * q * q - c.a6 * ob * p + pitch[2]
              + w3 * e3_dot) / c.b2
        e4, e4_dot = wrap_angle(ref[3] - psi), ref[4] - r
        s4 = e4_dot + w4 * e4
        u4 = (eps4 * sig(s4) + k3 * s4 - c.a7 * p * q - c.a8 * r * r + ref[5]
              + w4 * e4_dot) / c.b3
        self.errors = (e1, e2, e3, e4, ex, ey)
        self.surfaces = (s1, s2, s3, s4, sx, sy)
        if self.adaptive:
            self.adapt((e1, e2, e3, e4), (s1, s2, s3, s4),
                       (g1, 1.0 / c.b1, 1.0 / c.b2, 1.0 / c.b3))
        return self.rotor_command(u1, u2, u3, u4)

    def adapt(self, errors, surfaces, plant_gains):
        """
        Backpropagation update of eps and w (eqs. 29-32), projected onto bounds.

        Gradient descent on E = e^2/2 through the switching term G eps tanh(s)
        with ds/dw = e and dy/dU = 1 (the paper's assumption).
        """
        ops = self.ops
        new_eps, new_w = [], []
        for e, s, g, eta, eps, w in zip(errors, surfaces, plant_gains, self.eta, self.eps,
                                        self.slope):
            th = ops.tanh(s)
            new_eps.append(eps + eta * e * g * th)
            new_w.append(w + eta * e * e * g * eps * (1.0 - th * th))
        lo, hi = self.eps_bounds
        self.eps = tuple(ops.clip(v, lo, hi) for v in new_eps)
        lo, hi = self.w_bounds
        self.slope = tuple(ops.clip(v, lo, hi) for v in new_w)


class PidController(CascadedController):
    """Cascaded baseline: PID on position, feedback-linearised PD on attitude and yaw."""

    kind = 'pid'
    Params = PidParams
    CARRIES = CascadedController.CARRIES + ('integral',)

    def reset(self):
        super().reset()
        p, col = self.tuning, self.column
        self.kp = col([q.position_kp for q in p])
        self.ki = col([q.position_ki for q in p])
        self.kd = col([q.position_kd for q in p])
        self.att_kp = col([q.attitude_kp for q in p])
        self.att_kd = col([q.attitude_kd for q in p])
        self.integral_limit = col([q.integral_limit for q in p])
        self.integral = (self.zero,) * 3

    def compute(self, x, ref):
        """Return the rotor speeds for state x and reference ref."""
        ops, m, c = self.ops, self.mass, self.model
        phi, p, theta, q, psi, r, px, vx, py, vy, pz, vz = x
        position, velocity = (px, py, pz), (vx, vy, vz)
        errors = [d - a for d, a in zip(ref[0], position)]
        rates = [d - a for d, a in zip(ref[1], velocity)]
        lim = self.integral_limit
        self.integral = tuple(ops.clip(i + e * self.period, -lim, lim)
                              for i, e in zip(self.integral, errors))
        drag = (c.kftx, c.kfty, c.kftz)
        acc = [a + self.kp * e + self.kd * v + self.ki * i + k / m * vel
               for a, e, v, i, k, vel in zip(ref[2], errors, rates, self.integral, drag, velocity)]
        u1 = m * (acc[2] + c.gravity) / ops.maximum(ops.cos(phi) * ops.cos(theta), COS_FLOOR)
        thrust = ops.clip(u1, self.thrust_min, self.thrust_max)
        roll, pitch = self.filtered_angles(*self.desired_angles(
            m * acc[0] / thrust, m * acc[1] / thrust, psi))
        ob, kp, kd = self.omega_bar, self.att_kp, self.att_kd
        u2 = (roll[2] + kp * (roll[0] - phi) + kd * (roll[1] - p) - c.a1 * q * r
              - c.a2 * p * p - c.a3 * ob * q) / c.b1
        u3 = (pitch[2] + kp * (pitch[0] - theta) + kd * (pitch[1] - q) - c.a4 * p * r
              - c.a5 * q * q - c.a6 * ob * p) / c.b2
        e_psi = wrap_angle(ref[3] - psi)
        u4 = (ref[5] + kp * e_psi + kd * (ref[4] - r) - c.a7 * p * q - c.a8 * r * r) / c.b3
        self.errors = (errors[2], roll[0] - phi, pitch[0] - theta, e_psi, errors[0], errors[1])
        return self.rotor_command(u1, u2, u3, u4)


# The registry: the common group's choices, the scenario's sections, the nodes' parameters,
# the command lines, the studies and the docs read it. These four come in through this
# package's entry points (setup.py), as a plugin's do (quad_smc_nn/core/plugins.py).
SMC = Registered(SlidingModeController, 'SMC', 'sign, frozen gains')
SMC_NN = Registered(SlidingModeController, 'SMC-NN', 'tanh, adaptive gains')
PID = Registered(PidController, 'PID', 'cascaded PID baseline')
ISMC_A = Registered(IntegralSlidingModeController, 'ISMC-A',
                    'beyond the paper: integral SMC, boundary layer, adaptive disturbance '
                    'estimates and gains that do not wind up')
OWN = {'smc': SMC, 'smc_nn': SMC_NN, 'pid': PID, 'ismc_adaptive': ISMC_A}
# Section names a controller's group may not take (the scenario's and the nodes' own).
RESERVED = ('name', 'vehicle', 'sim', 'disturbance', 'controller', 'trajectory', 'check',
            'graph', 'sim_node', 'controller_node', 'trajectory_node', 'viz')


def contract_check() -> Callable[[str, object], Optional[str]]:
    """
    Return a check of registry entries against the controller contract (one registry's).

    The check returns what breaks the contract in an entry, or None: a Registered whose
    class is a CascadedController with a ``Params`` ParamGroup, its group name not one of
    RESERVED nor another class's, its defaults valid.
    """
    groups: Dict[str, type] = {}

    def check(name: str, entry) -> Optional[str]:
        if not isinstance(entry, Registered):
            return f'its object is a {type(entry).__name__}, not a Registered'
        cls = entry.cls
        if not (isinstance(cls, type) and issubclass(cls, CascadedController)):
            return f'{cls!r} is not a CascadedController'
        if not callable(getattr(cls, 'compute', None)):
            return f'{cls.__name__} has no compute(state, reference)'
        group = getattr(cls, 'Params', None)
        if not (isinstance(group, type) and issubclass(group, ParamGroup) and group.GROUP):
            return f'{cls.__name__}.Params is not a ParamGroup with a GROUP name'
        if group.GROUP in RESERVED or groups.get(group.GROUP, group) is not group:
            return f'its group name {group.GROUP!r} is taken'
        try:
            group()
        except ParameterError as error:
            return f'a default of its group is invalid ({error})'
        groups[group.GROUP] = group
        return None

    return check


CONTROLLERS: Dict[str, Registered]
CONTROLLERS, PLUGIN_PROBLEMS = load_plugins(CONTROLLERS_GROUP, contract_check(), OWN)
# Each controller's group once (smc and smc_nn share one), in the registry's order.
TUNING_GROUPS: Tuple[type, ...] = tuple(dict.fromkeys(r.group for r in CONTROLLERS.values()))
# The names of the one flat group that came before the groups: refused, naming the new one.
_FLAT = (('', SmcParams), ('pid_', PidParams), ('ismc_', IsmcParams))


@dataclass(frozen=True)
class ControllerParams(ParamGroup):
    """What every controller shares: which one flies, the tilt limit, command filter, mixer."""

    GROUP = 'controller'
    RENAMED = {prefix + name: f'{group.GROUP}.{name}' for prefix, group in _FLAT
               for name in group.__dataclass_fields__}
    kind: str = spec('smc_nn', '', 'controller: ' + ', '.join(
        f'{k} ({c.doc})' for k, c in CONTROLLERS.items()), choices=tuple(CONTROLLERS))
    tilt_limit: float = spec(35.0, 'deg', 'limit of the desired roll and pitch', 1.0, 89.0)
    thrust_floor: float = spec(0.1, '', 'U1 floor before it divides Ux, Uy, in m g', 0.01, 1.0)
    filter_omega: float = spec(20.0, 'rad/s', 'desired-angle filter natural frequency', 0.1, 1e3)
    filter_zeta: float = spec(1.0, '', 'desired-angle filter damping', 0.1, 10.0)
    mixer: str = spec('clip', '', 'mixer: clip (each rotor to [0, w_max], the paper) or '
                      'attitude_priority (keep the moments, give up collective thrust first)',
                      choices=MIXERS)

    def __post_init__(self):
        if isinstance(self.kind, str) and self.kind in PLUGIN_PROBLEMS:  # asked for by name
            raise ParameterError(f'controller.kind: {PLUGIN_PROBLEMS[self.kind]}')
        super().__post_init__()

    @property
    def group(self) -> type:
        """Return the class of the selected controller's own group."""
        return CONTROLLERS[self.kind].group


def controller_params(kind: str = 'smc_nn', **fields) -> Tuple[ControllerParams, ParamGroup]:
    """
    Return (the common group, the own group) of controller ``kind`` from one set of names.

    A name of :class:`ControllerParams` goes to the common group, any other to the
    controller's own (``controller_params('pid', tilt_limit=20, position_kp=6)``);
    a name of neither is a ParameterError.
    """
    group = ControllerParams().updated(kind=kind).group
    common = {k: v for k, v in fields.items()  # (an old flat name: refused, naming the new)
              if k in ControllerParams.__dataclass_fields__
              or (k in ControllerParams.RENAMED and k not in group.__dataclass_fields__)}
    params = ControllerParams().updated(kind=kind, **common)
    own = group().updated(**{k: v for k, v in fields.items() if k not in common})
    return params, own


def make_controller(vehicle, params, tuning, period: float) -> CascadedController:
    """Build the controller that ``params`` (one or one per world) select, with ``tuning``."""
    kinds = {p.kind for p in params} if is_batch(params) else {params.kind}
    classes = {CONTROLLERS[k].cls for k in kinds}
    if len(classes) != 1:
        raise ValueError('a batch cannot mix controller classes (PID, SMC, ISMC-A): fly them '
                         'as separate batches')
    return classes.pop()(vehicle, params, tuning, period)
