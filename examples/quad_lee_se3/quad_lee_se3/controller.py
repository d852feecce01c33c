"""
Geometric tracking control on SE(3) as a quad_smc_nn controller plugin (``lee_se3``).

The controller of T. Lee, M. Leok and N. H. McClamroch, "Geometric tracking control of a
quadrotor UAV on SE(3)", 49th IEEE Conference on Decision and Control (CDC), 2010,
pp. 5420-5425, doi:10.1109/CDC.2010.5717652, in the practical form of RotorPy's
``SE3Control`` (rotorpy/controllers/quadrotor_control.py), written for the world z up
frame of this package (SPEC 4; Lee's paper has z down, so the signs of g and e3 flip):

    F   = m (x_d'' - kx e_x - kv e_v + g e3) + Kft v        e_x = x - x_d, e_v = v - v_d
    U1  = F . R e3
    b3d = F / |F|,  b2d = b3d x b1c / |b3d x b1c|,  b1d = b2d x b3d,
    b1c = (cos psi_d, sin psi_d, 0),  R_d = [b1d b2d b3d]
    e_R = vee(R_d^T R - R^T R_d) / 2,  e_W = W - W_d
    M   = J (-kR e_R - kw e_W + W_d') + W x J W

R = Rz(psi) Ry(theta) Rx(phi) of the measured ZYX angles. Choices and simplifications:

- Gains are per axis and normalised as RotorPy's are: kx, kv by the mass (1/s^2, 1/s),
  kR, kw by the inertia (1/s^2, 1/s); Lee's kx is m kx here, his kR is J kR.
- W_d = (0, 0, psi_d') and W_d' = (0, 0, psi_d''): the reference's yaw rate and
  acceleration only, as RotorPy (which also drops W_d'). Lee's full W_d, W_d' need the
  jerk and snap of the path, which a Reference does not carry; his terms
  -J (W^ R^T R_d W_d - R^T R_d W_d') reduce to the yaw feed-forward at R = R_d.
- F is tilt-limited like the built-ins' desired angles: its vertical part has the floor
  ``controller.thrust_floor`` m g and its horizontal part is scaled to at most
  ``controller.tilt_limit`` from the vertical (Lee has no limit). Kft v compensates the
  model's translational drag, as the built-in controllers do. No command filter.
- The moment acts on the paper's plant (SPEC 4, eqs. 9-14): body torques d U2, d U3, U4
  and J eta'' = (Euler equations in the Euler rates eta') + torque, that is, the plant
  takes the Euler rates as its body rates W. The controller does the same (W = eta'),
  so M is exactly the plant's torque: U2 = M_x / d, U3 = M_y / d, U4 = M_z, with the
  plant's W x J W (a1, a4, a7), aerodynamic friction (a2, a5, a8) and rotor gyroscopic
  term (a3, a6, with Omega_bar of the last sample, as the built-ins use) compensated.
  (Mapping an exact SO(3) body-rate law through T(eta)^-1 instead routes roll and pitch
  demand into the Euler yaw channel, whose authority on this plant is Kd-small: it
  saturated the rotors and flipped the vehicle on the lemniscate's take-off.)
- U1..U4 are mixed by ``rotor_command`` (``controller.mixer``) like the built-ins'.

Telemetry (the shared layout of :mod:`quad_smc_nn.core.cascade`): ``errors`` are the
reference minus the state for z, x, y, and -e_R (the rotation from the vehicle to R_d,
body axes) for phi, theta, psi; ``surfaces`` hold each channel's feedback acceleration
(kx (x_d - x) + kv (v_d - v) in m/s^2 for z, x, y; -kR e_R - kw e_W in rad/s^2 for roll,
pitch, yaw), the analogue of a sliding controller's k s; ``attitude`` holds the ZYX
roll and pitch of R_d twice (desired and commanded are the same: no filter).
"""

from dataclasses import dataclass

from quad_smc_nn.core.cascade import CascadedController, COS_FLOOR, Registered
from quad_smc_nn.core.params import ParamGroup, spec

_TINY = 1e-9  # N: the horizontal force below which no tilt limit is needed


@dataclass(frozen=True)
class LeeParams(ParamGroup):
    """The SE(3) controller's gains, per axis, normalised by the mass and the inertia."""

    GROUP = 'lee_se3'
    kx_x: float = spec(10.0, '1/s^2', 'position gain kx/m along world x', 0.0, 1e3)
    kx_y: float = spec(10.0, '1/s^2', 'position gain kx/m along world y', 0.0, 1e3)
    kx_z: float = spec(10.0, '1/s^2', 'position gain kx/m along world z', 0.0, 1e3)
    kv_x: float = spec(6.0, '1/s', 'velocity gain kv/m along world x', 0.0, 1e3)
    kv_y: float = spec(6.0, '1/s', 'velocity gain kv/m along world y', 0.0, 1e3)
    kv_z: float = spec(6.0, '1/s', 'velocity gain kv/m along world z', 0.0, 1e3)
    kr_roll: float = spec(900.0, '1/s^2', 'attitude gain kR/Ix about body x', 0.0, 1e5)
    kr_pitch: float = spec(900.0, '1/s^2', 'attitude gain kR/Iy about body y', 0.0, 1e5)
    kr_yaw: float = spec(100.0, '1/s^2', 'attitude gain kR/Iz about body z', 0.0, 1e5)
    kw_roll: float = spec(60.0, '1/s', 'angular-rate gain kw/Ix about body x', 0.0, 1e4)
    kw_pitch: float = spec(60.0, '1/s', 'angular-rate gain kw/Iy about body y', 0.0, 1e4)
    kw_yaw: float = spec(20.0, '1/s', 'angular-rate gain kw/Iz about body z', 0.0, 1e4)


def _cross(a, b):
    """Return a x b of two 3-tuples (floats or arrays)."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    """Return a . b of two 3-tuples (floats or arrays)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


class LeeSE3(CascadedController):
    """Geometric tracking on SE(3) (Lee, Leok, McClamroch 2010) on the paper's plant."""

    kind = 'lee_se3'
    Params = LeeParams

    def reset(self):
        """Return to the initial state: the gains as columns, no memory but Omega_bar."""
        super().reset()
        p, col = self.tuning, self.column
        self.kx = tuple(col([getattr(q, 'kx_' + a) for q in p]) for a in 'xyz')
        self.kv = tuple(col([getattr(q, 'kv_' + a) for q in p]) for a in 'xyz')
        axes = ('roll', 'pitch', 'yaw')
        self.kr = tuple(col([getattr(q, 'kr_' + a) for q in p]) for a in axes)
        self.kw = tuple(col([getattr(q, 'kw_' + a) for q in p]) for a in axes)
        self.tan_tilt = self.ops.sin(self.tilt) / self.ops.cos(self.tilt)

    def thrust_vector(self, x, ref):
        """Return the desired force F (world, N), tilt-limited, and the position feedback."""
        ops, m, c = self.ops, self.mass, self.model
        position, velocity = (x[6], x[8], x[10]), (x[7], x[9], x[11])
        errors = tuple(d - a for d, a in zip(ref[0], position))  # x_d - x = -e_x
        rates = tuple(d - a for d, a in zip(ref[1], velocity))  # v_d - v = -e_v
        feedback = tuple(kx * e + kv * r
                         for kx, kv, e, r in zip(self.kx, self.kv, errors, rates))
        drag = (c.kftx, c.kfty, c.kftz)
        fx, fy, fz = (m * (a + f) + k * v
                      for a, f, k, v in zip(ref[2], feedback, drag, velocity))
        fz = ops.maximum(fz + m * c.gravity, self.thrust_min)
        horizontal = ops.sqrt(fx * fx + fy * fy)
        scale = ops.minimum(1.0, fz * self.tan_tilt / ops.maximum(horizontal, _TINY))
        return (fx * scale, fy * scale, fz), errors, feedback

    def compute(self, x, ref):
        """Return the rotor speeds for state x and reference ref."""
        ops, c = self.ops, self.model
        phi, dphi, theta, dtheta, psi, dpsi = x[0], x[1], x[2], x[3], x[4], x[5]
        sphi, cphi = ops.sin(phi), ops.cos(phi)
        sth, cth = ops.sin(theta), ops.cos(theta)
        spsi, cpsi = ops.sin(psi), ops.cos(psi)
        # R = Rz(psi) Ry(theta) Rx(phi), by columns (body axes in the world frame).
        r1 = (cpsi * cth, spsi * cth, -sth)
        r2 = (cpsi * sth * sphi - spsi * cphi, spsi * sth * sphi + cpsi * cphi, cth * sphi)
        r3 = (cpsi * sth * cphi + spsi * sphi, spsi * sth * cphi - cpsi * sphi, cth * cphi)
        w = (dphi, dtheta, dpsi)  # the plant's body rates (its eqs. 9-14)
        force, errors, feedback = self.thrust_vector(x, ref)
        u1 = _dot(force, r3)
        # The desired attitude R_d = [b1d b2d b3d].
        norm = ops.sqrt(_dot(force, force))
        b3 = tuple(f / norm for f in force)
        heading = (ops.cos(ref[3]), ops.sin(ref[3]), 0.0 * norm)
        b2 = _cross(b3, heading)
        n2 = ops.sqrt(_dot(b2, b2))  # > 0: b3 is within the tilt limit of the vertical
        b2 = tuple(v / n2 for v in b2)
        b1 = _cross(b2, b3)
        # e_R = vee(E - E^T) / 2 with E = R_d^T R, E_ij = b_i . r_j.
        e_r = (0.5 * (_dot(b3, r2) - _dot(b2, r3)), 0.5 * (_dot(b1, r3) - _dot(b3, r1)),
               0.5 * (_dot(b2, r1) - _dot(b1, r2)))
        # The desired rate: the yaw rate psi_d' (RotorPy's W_d), its derivative psi_d''.
        e_w = (w[0], w[1], w[2] - ref[4])
        fb = tuple(-kr * er - kw * ew for kr, kw, er, ew in zip(self.kr, self.kw, e_r, e_w))
        # U2..U4: Lee's moment M = J W' + W x J W through the plant's own rotational model
        # (eqs. 9-14), whose gyroscopic terms a1, a4, a7 are W x J W, with its friction
        # and rotor terms compensated too (Omega_bar of the last sample).
        ob = self.omega_bar
        u2 = (fb[0] - c.a1 * dtheta * dpsi - c.a2 * dphi * dphi - c.a3 * ob * dtheta) / c.b1
        u3 = (fb[1] - c.a4 * dphi * dpsi - c.a5 * dtheta * dtheta - c.a6 * ob * dphi) / c.b2
        u4 = (fb[2] + ref[5] - c.a7 * dphi * dtheta - c.a8 * dpsi * dpsi) / c.b3
        # Telemetry: errors and feedback in the shared layout (z, phi, theta, psi, x, y).
        theta_d = ops.asin(ops.clip(-b1[2], -1.0, 1.0))
        phi_d = ops.asin(ops.clip(b2[2] / ops.maximum(ops.cos(theta_d), COS_FLOOR), -1.0, 1.0))
        self.attitude = (phi_d, theta_d, phi_d, theta_d)
        self.errors = (errors[2], -e_r[0], -e_r[1], -e_r[2], errors[0], errors[1])
        self.surfaces = (feedback[2], fb[0], fb[1], fb[2], feedback[0], feedback[1])
        return self.rotor_command(u1, u2, u3, u4)


ENTRY = Registered(LeeSE3, 'Lee SE(3)', 'geometric tracking on SE(3), Lee et al. 2010')
