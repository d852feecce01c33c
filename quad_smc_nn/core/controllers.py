"""
SMC, SMC-NN (SPEC 6, eqs. 21-32) and a cascaded PID baseline, and their registry.

Contract shared by every controller (tested for each entry of :data:`CONTROLLERS`):
``compute(state, reference)`` takes the measured 12-state and a
:class:`quad_smc_nn.core.trajectories.Reference` once per control period and
returns the four rotor speed commands (rad/s) within [0, w_max]; ``telemetry()``
returns the labelled internals (gains, surfaces, errors, demanded U) of that
sample. A controller is one world (floats) or a batch (arrays), like the plant:
one parameter set, or a sequence of them (one per world).
"""

from typing import Dict, NamedTuple

import numpy as np
from quad_smc_nn.core.cascade import (  # noqa: F401 (re-exported: the layout and the base)
    _expm, ADAPTIVE_NAMES, ATTITUDE_NAMES, CascadedController, CommandFilter, COS_FLOOR,
    DEMAND_NAMES, ERROR_NAMES, GAIN_NAMES, SURFACE_NAMES, telemetry_labels, TELEMETRY_SECTIONS)
from quad_smc_nn.core.ismc import IntegralSlidingModeController
from quad_smc_nn.core.ops import is_batch, wrap_angle


class SlidingModeController(CascadedController):
    """
    SMC with sign() and frozen gains, or SMC-NN with tanh() and adaptive eps, w.

    Per world, ``kind`` is 'smc' or 'smc_nn'; a batch may mix both.
    """

    kind = 'smc'

    def reset(self):
        super().reset()
        col = self.column
        p = self.params
        self.smooth = col([q.kind == 'smc_nn' for q in p])
        self.adaptive = any(q.kind == 'smc_nn' for q in p)
        eta_scale = [0.0 if q.kind != 'smc_nn' else (
            1.0 if q.adaptation == 'per_sample' else self.period) for q in p]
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

    def reset(self):
        super().reset()
        p, col = self.params, self.column
        self.kp = col([q.pid_position_kp for q in p])
        self.ki = col([q.pid_position_ki for q in p])
        self.kd = col([q.pid_position_kd for q in p])
        self.att_kp = col([q.pid_attitude_kp for q in p])
        self.att_kd = col([q.pid_attitude_kd for q in p])
        self.integral_limit = col([q.pid_integral_limit for q in p])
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


class Registered(NamedTuple):
    """One controller of the registry: its class, its label in tables and its meaning."""

    cls: type
    label: str
    doc: str


# The registry: params' choices, the command lines, the studies and the docs read it.
CONTROLLERS: Dict[str, Registered] = {
    'smc': Registered(SlidingModeController, 'SMC', 'sign, frozen gains'),
    'smc_nn': Registered(SlidingModeController, 'SMC-NN', 'tanh, adaptive gains'),
    'pid': Registered(PidController, 'PID', 'cascaded PID baseline'),
    'ismc_adaptive': Registered(IntegralSlidingModeController, 'ISMC-A',
                                'beyond the paper: integral SMC, boundary layer, adaptive '
                                'disturbance estimates and gains that do not wind up'),
}


def make_controller(vehicle, params, period: float) -> CascadedController:
    """Build the controller that ``params`` (one or one per world) select."""
    kinds = {p.kind for p in params} if is_batch(params) else {params.kind}
    classes = {CONTROLLERS[k].cls for k in kinds}
    if len(classes) != 1:
        raise ValueError('a batch cannot mix controller classes (PID, SMC, ISMC-A): fly them '
                         'as separate batches')
    return classes.pop()(vehicle, params, period)
