"""
Beyond the paper: ``ismc_adaptive``, an integral sliding-mode controller that does not wind up.

The same cascade as SMC and SMC-NN (position -> desired angles -> command
filter -> attitude), with four changes, each a textbook remedy for a weakness
the robustness study shows (docs/model.md#beyond-the-paper-ismc_adaptive):

1. a boundary layer ``sat(s / Phi)`` instead of ``sign(s)`` (Slotine & Li 1991,
   sec. 7.3): no chattering;
2. an adaptive disturbance estimate ``d`` in the altitude and position loops,
   ``d' = gamma s``, which makes the surface an integral sliding surface (Utkin &
   Shi 1996): a constant wind, a payload or a mass error leaves no offset;
3. adaptation that does not wind up: ``d`` and the switching gains are frozen
   while the thrust, a rotor or the tilt is saturated, or while the error is
   beyond its limit (conditional integration), projected onto bounds, and the
   gains leak back to their nominal value (sigma-modification, Ioannou & Sun
   1996, sec. 8.4); the switching-gain law is normalised per channel by eps0
   and Phi, so one rate suits channels whose plant gains differ 90x;
4. a take-off governor: the position error in the surface is limited, so the
   take-off climbs at lambda times the limit instead of demanding ten times the
   thrust the rotors have.
"""

from dataclasses import dataclass
import math

from quad_smc_nn.core.cascade import CascadedController, COS_FLOOR
from quad_smc_nn.core.model import unmix_attitude_priority
from quad_smc_nn.core.ops import wrap_angle
from quad_smc_nn.core.params import ParamGroup, spec


@dataclass(frozen=True)
class IsmcParams(ParamGroup):
    """ISMC-A (docs/model.md#beyond-the-paper-ismc_adaptive), per channel: z, xy, attitude, yaw."""

    GROUP = 'ismc'
    lambda_z: float = spec(3.0, '1/s', 'altitude surface slope', 0.0, 1e3)
    lambda_xy: float = spec(3.0, '1/s', 'x, y surface slope', 0.0, 1e3)
    lambda_attitude: float = spec(3.0, '1/s', 'roll, pitch surface slope', 0.0, 1e4)
    lambda_yaw: float = spec(8.0, '1/s', 'yaw surface slope', 0.0, 1e4)
    k_z: float = spec(4.0, '1/s', 'altitude surface gain', 0.0, 1e4)
    k_xy: float = spec(4.0, '1/s', 'x, y surface gain', 0.0, 1e4)
    k_attitude: float = spec(70.0, '1/s', 'roll, pitch surface gain', 0.0, 1e4)
    k_yaw: float = spec(8.0, '1/s', 'yaw surface gain', 0.0, 1e4)
    eps_z: float = spec(0.5, 'm/s^2', 'initial altitude switching gain', 0.0, 1e3)
    eps_xy: float = spec(0.5, 'm/s^2', 'initial x, y switching gain', 0.0, 1e3)
    eps_attitude: float = spec(2.0, '1/s^2', 'initial roll, pitch switching gain', 0.0, 1e4)
    eps_yaw: float = spec(1.0, '1/s^2', 'initial yaw switching gain', 0.0, 1e4)
    boundary_z: float = spec(0.2, 'm/s', 'altitude boundary layer Phi', 1e-6, 1e3)
    boundary_xy: float = spec(0.2, 'm/s', 'x, y boundary layer Phi', 1e-6, 1e3)
    boundary_attitude: float = spec(0.5, 'rad/s', 'roll, pitch boundary layer Phi', 1e-6, 1e3)
    boundary_yaw: float = spec(0.5, 'rad/s', 'yaw boundary layer Phi', 1e-6, 1e3)
    gamma_eps: float = spec(0.5, '1/s', 'switching-gain rate, per eps0 and per boundary layer '
                            'of |s| outside it', 0.0, 1e3)
    leakage_eps: float = spec(0.1, '1/s', 'switching-gain leakage to eps0 (sigma-modification)',
                              0.0, 1e3)
    eps_ratio_max: float = spec(4.0, '', 'switching gains stay in [eps0, this eps0]', 1.0, 1e3)
    gamma_z: float = spec(30.0, '1/s^2', 'altitude disturbance-estimate rate', 0.0, 1e4)
    gamma_xy: float = spec(30.0, '1/s^2', 'x, y disturbance-estimate rate', 0.0, 1e4)
    leakage_estimate: float = spec(0.0, '1/s', 'disturbance-estimate leakage', 0.0, 1e3)
    estimate_max: float = spec(5.0, 'm/s^2', 'disturbance-estimate bound (projection)', 0.0, 1e3)
    error_limit_z: float = spec(1.0, 'm', 'altitude error limit of the surface (climb rate '
                                'lambda_z times this)', 1e-3, 1e4)
    thrust_filter: float = spec(0.03, 's', 'time constant of the low-pass on the altitude '
                                'feedback; 0 = none', 0.0, 10.0)
    error_limit_xy: float = spec(1.0, 'm', 'x, y error limit of the surface', 1e-3, 1e4)


# Channel order of the per-channel states: z, x, y (translational), phi, theta, psi.
ORDER = ('z', 'xy', 'xy', 'attitude', 'attitude', 'yaw')


class IntegralSlidingModeController(CascadedController):
    """Integral SMC with boundary layer, adaptive estimates and anti-windup (one or a batch)."""

    kind = 'ismc_adaptive'
    Params = IsmcParams
    # Across a retune the estimates and the low-pass are kept, and each adapted switching
    # gain unless its initial value (eps_z, ...) changed.
    CARRIES = CascadedController.CARRIES + ('estimate', 'altitude_feedback', 'saturated')
    RESTARTS = {'eps': tuple('eps_' + k for k in ORDER)}

    def reset(self):
        super().reset()
        p, col, zero = self.tuning, self.column, self.zero

        def group(name):
            return col([getattr(q, name) for q in p])

        self.lam = tuple(group('lambda_' + k) for k in ORDER)
        self.gain = tuple(group('k_' + k) for k in ORDER)
        self.layer = tuple(group('boundary_' + k) for k in ORDER)
        self.eps0 = tuple(group('eps_' + k) for k in ORDER)
        self.eps = tuple(e + zero for e in self.eps0)
        self.eps_top = tuple(e * group('eps_ratio_max') for e in self.eps0)
        self.gamma_eps, self.leak_eps = group('gamma_eps'), group('leakage_eps')
        self.gamma_d = (group('gamma_z'), group('gamma_xy'), group('gamma_xy'))
        self.leak_d, self.d_max = group('leakage_estimate'), group('estimate_max')
        self.limit = (group('error_limit_z'), group('error_limit_xy'), group('error_limit_xy'))
        self.estimate = (zero, zero, zero)
        self.saturated = zero
        self.altitude_feedback = zero
        self.smoothing = col([1.0 if q.thrust_filter == 0.0 else
                              1.0 - math.exp(-self.period / q.thrust_filter) for q in p])
        self.slopes = (self.lam[0], self.lam[3], self.lam[4], self.lam[5])

    def gains(self):
        """Return eps (z, phi, theta, psi) and the surface slopes lambda (GAIN_NAMES order)."""
        return (self.eps[0], self.eps[3], self.eps[4], self.eps[5]) + self.slopes

    def adaptive_states(self):
        """Return d_z, d_x, d_y, eps_x, eps_y and the saturation flag (ADAPTIVE_NAMES)."""
        return self.estimate + (self.eps[1], self.eps[2], self.saturated)

    def _limited(self, error, rate, limit):
        """Return (e limited to +-limit, d/dt of it, 1 inside the limit else 0)."""
        ops = self.ops
        inside = ops.where(ops.maximum(error, -error) < limit, 1.0, 0.0)
        return ops.clip(error, -limit, limit), rate * inside, inside

    def _switch(self, i, s):
        """Return the switching term eps_i sat(s / Phi_i) of channel i."""
        return self.eps[i] * self.ops.clip(s / self.layer[i], -1.0, 1.0)

    def compute(self, x, ref):
        """Return the rotor speeds for state x and reference ref."""
        ops, m, c = self.ops, self.mass, self.model
        phi, p, theta, q, psi, r, px, vx, py, vy, pz, vz = x
        lam, gain = self.lam, self.gain
        inv_m = 1.0 / m
        surfaces, inside = [], []
        # Translation (z, x, y): s = e' + lambda sat(e), v = a_d + drag + lambda sat(e)'
        # + k s + eps sat(s / Phi) + d  (the acceleration the loop asks for).
        accel = []
        for i, (ed, e_pos, vd, v, ad, drag) in enumerate((
                (ref[0][2], pz, ref[1][2], vz, ref[2][2], c.kftz),
                (ref[0][0], px, ref[1][0], vx, ref[2][0], c.kftx),
                (ref[0][1], py, ref[1][1], vy, ref[2][1], c.kfty))):
            e, e_rate, within = self._limited(ed - e_pos, vd - v, self.limit[i])
            s = (vd - v) + lam[i] * e
            surfaces.append(s)
            inside.append(within)
            accel.append(ad + drag * inv_m * v + lam[i] * e_rate + gain[i] * s
                         + self._switch(i, s) + self.estimate[i])
        # Altitude feedback through a first-order low-pass (sensor noise stays out of U1).
        feedforward = ref[2][2] + c.kftz * inv_m * vz
        self.altitude_feedback = self.altitude_feedback + self.smoothing * (
            accel[0] - feedforward - self.altitude_feedback)
        g1 = m / ops.maximum(ops.cos(phi) * ops.cos(theta), COS_FLOOR)
        u1 = g1 * (feedforward + self.altitude_feedback + c.gravity)
        thrust = ops.clip(u1, self.thrust_min, self.thrust_max)
        phi_d, theta_d = self.desired_angles(m / thrust * accel[1], m / thrust * accel[2], psi)
        tilted = ops.where(ops.maximum(ops.maximum(phi_d, -phi_d), ops.maximum(theta_d, -theta_d))
                           >= self.tilt - 1e-9, 1.0, 0.0)
        roll, pitch = self.filtered_angles(phi_d, theta_d)
        ob = self.omega_bar
        # Attitude and yaw: s = e' + lambda e, the SMC law of eqs. 21-23 with sat().
        e2, e2_dot = roll[0] - phi, roll[1] - p
        s2 = e2_dot + lam[3] * e2
        u2 = (roll[2] + lam[3] * e2_dot + gain[3] * s2 + self._switch(3, s2) - c.a1 * q * r
              - c.a2 * p * p - c.a3 * ob * q) / c.b1
        e3, e3_dot = pitch[0] - theta, pitch[1] - q
        s3 = e3_dot + lam[4] * e3
        u3 = (pitch[2] + lam[4] * e3_dot + gain[4] * s3 + self._switch(4, s3) - c.a4 * p * r
              - c.a5 * q * q - c.a6 * ob * p) / c.b2
        e4, e4_dot = wrap_angle(ref[3] - psi), ref[4] - r
        s4 = e4_dot + lam[5] * e4
        u4 = (ref[5] + lam[5] * e4_dot + gain[5] * s4 + self._switch(5, s4) - c.a7 * p * q
              - c.a8 * r * r) / c.b3
        speeds, mixer_saturated = self.mix(u1, u2, u3, u4)
        thrust_saturated = ops.where((u1 > self.thrust_max) | (u1 < self.thrust_min), 1.0, 0.0) \
            if self.batched else float(u1 > self.thrust_max or u1 < self.thrust_min)
        saturated = ops.maximum(mixer_saturated, thrust_saturated)
        self.saturated = saturated
        self.errors = (ref[0][2] - pz, e2, e3, e4, ref[0][0] - px, ref[0][1] - py)
        self.surfaces = (surfaces[0], s2, s3, s4, surfaces[1], surfaces[2])
        self.adapt(surfaces + [s2, s3, s4], inside, saturated, ops.maximum(saturated, tilted))
        return speeds

    def mix(self, u1, u2, u3, u4):
        """Mix like the base (the configured mixer); also return whether a rotor clipped."""
        self.demand = (u1, u2, u3, u4)
        thrust = self.ops.clip(u1, 0.0, self.thrust_max)
        speeds, saturated = unmix_attitude_priority(thrust, u2, u3, u4, self.model, self.ops)
        if not self.priority:
            speeds = self.rotor_command(u1, u2, u3, u4)
        else:
            self.omega_bar = speeds[0] - speeds[1] + speeds[2] - speeds[3]
        return speeds, saturated

    def adapt(self, surfaces, inside, saturated, position_saturated):
        """
        Advance d and eps one control period (forward Euler), frozen while saturated.

        d_i' = gamma_i s_i - leakage d_i, |d_i| <= d_max, only while |e_i| is within its
        limit and the loop is not saturated; eps_i' = gamma eps0_i max(|s_i|/Phi_i - 1, 0)
        - leakage (eps_i - eps0_i), eps_i in [eps0_i, ratio eps0_i], frozen while saturated.
        """
        ops, dt = self.ops, self.period
        free = 1.0 - saturated
        free_xy = 1.0 - position_saturated
        estimates = []
        for i, (d, s, gamma) in enumerate(zip(self.estimate, surfaces, self.gamma_d)):
            gate = inside[i] * (free if i == 0 else free_xy)
            step = gamma * s - self.leak_d * d
            estimates.append(ops.clip(d + dt * gate * step, -self.d_max, self.d_max))
        self.estimate = tuple(estimates)
        eps = []
        for i, (e, s) in enumerate(zip(self.eps, surfaces)):
            excess = ops.maximum(ops.maximum(s, -s) / self.layer[i] - 1.0, 0.0)
            rate = self.gamma_eps * self.eps0[i] * excess - self.leak_eps * (e - self.eps0[i])
            gate = free if i in (0, 3, 4, 5) else free_xy
            eps.append(ops.clip(e + dt * gate * rate, self.eps0[i], self.eps_top[i]))
        self.eps = tuple(eps)
