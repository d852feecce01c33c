"""
The control laws of SPEC 6, recomputed by hand for one call of compute().

Each test builds a fresh controller, sets a non-zero Omega_bar (the previous
sample's, SPEC 6), calls ``compute()`` once at a tilted, rotating state with a
non-trivial reference, and compares the result and ``telemetry()`` with the
SPEC 6 equations written out below from the raw Table 1 / Table 2 numbers and
SPEC 5's chosen gains (never through the code's Coefficients or helpers).

Where the code makes a documented choice beyond SPEC (docs/model.md, "Choices of
ours") the hand computation follows it and says so. Tolerance: relative 1e-12
(the same arithmetic up to the order of the operations); looser only where a
difference of two larger numbers is compared, as stated there.
"""

import math

import pytest
from quad_smc_nn.core.controllers import controller_params, PidController, SlidingModeController
from quad_smc_nn.core.params import VehicleParams
from quad_smc_nn.core.trajectories import Reference
# Table 1 (with SPEC 5's Kd and thrust/weight 2) and an airframe with every term different.
from spec_model import AIRFRAMES, ASYMMETRIC, FRAMES, REL

PERIOD = 1.0 / 250.0  # SPEC 5: 250 Hz control

# Table 2 (z, phi, theta, psi) and SPEC 5's chosen gains.
EPS0 = (1.0, 2.0, 2.0, 2.0)
W0 = (40.0, 10.0, 10.0, 15.0)
ETA = 0.01
K1, K2, K3, K4, K5, K6 = 10.0, 10.0, 10.0, 2.0, 2.0, 5.0
ALPHA_X = ALPHA_Y = 1.0
EPS_POSITION = 1.0
TILT = math.radians(35.0)
WN, ZETA = 20.0, 1.0
EPS_BOUNDS, W_BOUNDS = (0.1, 50.0), (0.5, 200.0)
# Choices of ours (README): U1 floored at 0.1 m g before it divides Ux, Uy, and
# cos(phi) cos(theta) floored at 0.1 in m/(cos phi cos theta).
THRUST_FLOOR = 0.1
COS_FLOOR = 0.1
# The PID baseline's default gains (README: PID on position, feedback-linearised PD).
PID_KP, PID_KI, PID_KD, PID_ATT_KP, PID_ATT_KD, PID_I_LIMIT = 10.0, 2.0, 6.0, 400.0, 40.0, 2.0

NAMES = ('phi', 'p', 'theta', 'q', 'psi', 'r', 'x', 'vx', 'y', 'vy', 'z', 'vz')
# Tilted (phi, theta non-zero), rotating, moving; the reference is near but not at it.
STATE = {'phi': 0.12, 'p': -0.35, 'theta': -0.09, 'q': 0.42, 'psi': 0.6, 'r': -0.27,
         'x': 0.3, 'vx': -0.2, 'y': -0.15, 'vy': 0.25, 'z': 2.6, 'vz': 0.4}
REF = Reference((0.45, 0.1, 2.75), (0.05, -0.1, 0.3), (-0.02, 0.03, 0.1), 0.55, 0.08, -0.01)
OMEGA_BAR = 35.0  # rad/s, as left by a previous sample
KINDS = ('smc', 'smc_nn')


def state(**values):
    """Return the 12-state from STATE updated with ``values``."""
    merged = dict(STATE, **values)
    return [float(merged[name]) for name in NAMES]


def clip(v, lo, hi):
    """Clip v to [lo, hi]."""
    return min(max(v, lo), hi)


def sign(s):
    """Return the signum of s (0 for s = 0)."""
    return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)


def coefficients(a):
    """SPEC 4's a1..a11, b1..b3 written out from the raw parameters."""
    m, ix, iy, iz, jr = a['mass'], a['ixx'], a['iyy'], a['izz'], a['rotor_inertia']
    return {
        'a1': (iy - iz) / ix, 'a2': -a['kfax'] / ix, 'a3': -jr / ix,
        'a4': (iz - ix) / iy, 'a5': -a['kfay'] / iy, 'a6': jr / iy,
        'a7': (ix - iy) / iz, 'a8': -a['kfaz'] / iz,
        'a9': -a['kftx'] / m, 'a10': -a['kfty'] / m, 'a11': -a['kftz'] / m,
        'b1': a['arm_length'] / ix, 'b2': a['arm_length'] / iy, 'b3': 1.0 / iz,
    }


def rotor_limits(a):
    """Return (w_max, max thrust 4 Kp w_max^2, thrust floor 0.1 m g) from the raw numbers."""
    m, g, kp = a['mass'], a['gravity'], a['thrust_coefficient']
    w_max = math.sqrt(a['thrust_to_weight']) * math.sqrt(m * g / (4.0 * kp))
    return w_max, 4.0 * kp * w_max ** 2, THRUST_FLOOR * m * g


def desired_angles(ux, uy, psi):
    """SPEC 6: phi_d, theta_d from Ux, Uy, each clipped to the tilt limit."""
    phi_d = clip(math.asin(clip(ux * math.sin(psi) - uy * math.cos(psi), -1.0, 1.0)),
                 -TILT, TILT)
    ratio = (ux * math.cos(psi) + uy * math.sin(psi)) / math.cos(phi_d)
    theta_d = clip(math.asin(clip(ratio, -1.0, 1.0)), -TILT, TILT)
    return phi_d, theta_d


def wrap(angle):
    """Wrap to [-pi, pi): the code's yaw error (quad_smc_nn.core.ops.wrap_angle), beyond SPEC."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def spec_inverse_mixer(a, u1, u2, u3, u4):
    """SPEC 4's inverse of eq. 7, each w_i^2 clipped to [0, w_max^2]; U1 first to [0, max]."""
    kp, kd = a['thrust_coefficient'], a['drag_coefficient']
    w_max, thrust_max, _ = rotor_limits(a)
    u1 = clip(u1, 0.0, thrust_max)
    squares = (u1 / (4 * kp) - u2 / (2 * kp) + u4 / (4 * kd),
               u1 / (4 * kp) - u3 / (2 * kp) - u4 / (4 * kd),
               u1 / (4 * kp) + u2 / (2 * kp) + u4 / (4 * kd),
               u1 / (4 * kp) + u3 / (2 * kp) - u4 / (4 * kd))
    return tuple(math.sqrt(clip(s, 0.0, w_max ** 2)) for s in squares)


def spec_smc(a, kind, x, ref, ob, eps=EPS0, w=W0, eta=(ETA,) * 4, eps_bounds=EPS_BOUNDS,
             w_bounds=W_BOUNDS):
    """One SMC / SMC-NN sample of SPEC 6 by hand; returns every intermediate by name."""
    c = coefficients(a)
    m, g = a['mass'], a['gravity']
    sig = math.tanh if kind == 'smc_nn' else sign
    phi, p, theta, q, psi, r, px, vx, py, vy, pz, vz = x
    (xd, yd, zd), (vxd, vyd, vzd), (axd, ayd, azd) = ref.position, ref.velocity, ref.acceleration
    out = {}
    # Altitude: s1 = e1' + w1 e1; U1 = m/(cos x1 cos x3) [...] (cos product floored: ours).
    e1, e1_dot = zd - pz, vzd - vz
    s1 = e1_dot + w[0] * e1
    g1 = m / max(math.cos(phi) * math.cos(theta), COS_FLOOR)
    u1 = g1 * (eps[0] * sig(s1) + K6 * s1 - c['a11'] * vz + azd + w[0] * e1_dot + g)
    # Position: Ux = m/U1 [...] with U1 clipped to [0.1 m g, 4 Kp w_max^2] (ours, README).
    _, thrust_max, thrust_min = rotor_limits(a)
    thrust = clip(u1, thrust_min, thrust_max)
    ex, ex_dot = xd - px, vxd - vx
    ey, ey_dot = yd - py, vyd - vy
    sx = ex_dot + ALPHA_X * ex
    sy = ey_dot + ALPHA_Y * ey
    ux = m / thrust * (EPS_POSITION * sig(sx) + K4 * sx - c['a9'] * vx + axd + ALPHA_X * ex_dot)
    uy = m / thrust * (EPS_POSITION * sig(sy) + K5 * sy - c['a10'] * vy + ayd
                       + ALPHA_Y * ey_dot)
    phi_d, theta_d = desired_angles(ux, uy, psi)
    # A fresh filter has c = 0, c' = 0, so c'' = wn^2 (d - 0) - 2 zeta wn 0.
    roll = (0.0, 0.0, WN ** 2 * (phi_d - 0.0) - 2.0 * ZETA * WN * 0.0)
    pitch = (0.0, 0.0, WN ** 2 * (theta_d - 0.0) - 2.0 * ZETA * WN * 0.0)
    # Roll and pitch (with the gyroscopic terms a3 Ob x4, a6 Ob x2 cancelled), yaw.
    e2, e2_dot = roll[0] - phi, roll[1] - p
    s2 = e2_dot + w[1] * e2
    u2 = (eps[1] * sig(s2) + K1 * s2 - c['a1'] * q * r - c['a2'] * p ** 2 - c['a3'] * ob * q
          + roll[2] + w[1] * e2_dot) / c['b1']
    e3, e3_dot = pitch[0] - theta, pitch[1] - q
    s3 = e3_dot + w[2] * e3
    u3 = (eps[2] * sig(s3) + K2 * s3 - c['a4'] * p * r - c['a5'] * q ** 2 - c['a6'] * ob * p
          + pitch[2] + w[2] * e3_dot) / c['b2']
    e4, e4_dot = wrap(ref.yaw - psi), ref.yaw_rate - r
    s4 = e4_dot + w[3] * e4
    u4 = (eps[3] * sig(s4) + K3 * s4 - c['a7'] * p * q - c['a8'] * r ** 2
          + ref.yaw_acceleration + w[3] * e4_dot) / c['b3']
    out.update(g1=g1, thrust=thrust, ux=ux, uy=uy, phi_d=phi_d, theta_d=theta_d,
               errors=(e1, e2, e3, e4, ex, ey), surfaces=(s1, s2, s3, s4, sx, sy),
               demand=(u1, u2, u3, u4))
    # Adaptation (SMC-NN): eps += eta e G tanh s, w += eta e^2 G eps sech^2 s, G = (g1,
    # 1/b1, 1/b2, 1/b3). Both updates use the eps of before the sample (a simultaneous
    # step, as the code does it; SPEC's listing reads either way), then the projection.
    if kind == 'smc_nn':
        big_g = (g1, 1.0 / c['b1'], 1.0 / c['b2'], 1.0 / c['b3'])
        new_eps, new_w = [], []
        for e, s, gj, et, ej, wj in zip((e1, e2, e3, e4), (s1, s2, s3, s4), big_g, eta, eps, w):
            new_eps.append(ej + et * e * gj * math.tanh(s))
            new_w.append(wj + et * e ** 2 * gj * ej * (1.0 - math.tanh(s) ** 2))
        out['raw_gains'] = tuple(new_eps) + tuple(new_w)
        out['gains'] = (tuple(clip(v, *eps_bounds) for v in new_eps)
                        + tuple(clip(v, *w_bounds) for v in new_w))
    else:
        out['gains'] = tuple(eps) + tuple(w)
    out['speeds'] = spec_inverse_mixer(a, u1, u2, u3, u4)
    return out


def run(frame, kind, x=None, ref=REF, ob=OMEGA_BAR, **params):
    """Return (controller, rotor speeds) after one compute() on a fresh controller."""
    vehicle = VehicleParams(**AIRFRAMES[frame])
    cls = PidController if kind == 'pid' else SlidingModeController
    controller = cls(vehicle, *controller_params(kind, **params), PERIOD)
    controller.omega_bar = ob
    speeds = controller.compute(state() if x is None else x, ref)
    return controller, speeds


def assert_all_close(got, want, what, rel=REL):
    """Assert two sequences agree elementwise (exact for zeros)."""
    assert len(got) == len(want), what
    for i, (g, w) in enumerate(zip(got, want)):
        assert math.isclose(g, w, rel_tol=rel, abs_tol=0.0), (
            f'{what}[{i}]: got {g!r}, SPEC 6 by hand gives {w!r}')


# --- SMC and SMC-NN ------------------------------------------------------------------------

@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('kind', KINDS)
def test_u1_has_the_tilt_compensation(frame, kind):
    a = AIRFRAMES[frame]
    controller, _ = run(frame, kind)
    want = spec_smc(a, kind, state(), REF, OMEGA_BAR)
    phi, theta = STATE['phi'], STATE['theta']
    assert want['g1'] == a['mass'] / (math.cos(phi) * math.cos(theta))  # no floor here
    assert abs(want['g1'] / a['mass'] - 1.0) > 5e-3  # tilted enough to see it
    u1 = controller.telemetry()['demand'][0]
    assert math.isclose(u1, want['demand'][0], rel_tol=REL), (u1, want['demand'][0])


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('kind', KINDS)
def test_surfaces_and_errors_in_telemetry(frame, kind):
    controller, _ = run(frame, kind)
    want = spec_smc(AIRFRAMES[frame], kind, state(), REF, OMEGA_BAR)
    tele = controller.telemetry()
    assert_all_close(tele['errors'], want['errors'], 'errors')
    assert_all_close(tele['surfaces'], want['surfaces'], 'surfaces')
    # s = e' + w e with the Table 2 slopes: spot-check the z surface from the raw numbers.
    s_z = (REF.velocity[2] - STATE['vz']) + 40.0 * (REF.position[2] - STATE['z'])
    assert math.isclose(tele['surfaces'][0], s_z, rel_tol=REL)
    assert all(abs(s) > 1e-2 for s in want['surfaces'])  # sign and tanh differ clearly


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('kind', KINDS)
def test_desired_angles_and_fresh_filter(frame, kind):
    controller, _ = run(frame, kind)
    want = spec_smc(AIRFRAMES[frame], kind, state(), REF, OMEGA_BAR)
    # telemetry 'attitude' = (phi_d, theta_d, phi_c, theta_c); a fresh filter outputs c = 0.
    assert_all_close(controller.telemetry()['attitude'],
                     (want['phi_d'], want['theta_d'], 0.0, 0.0), 'attitude')
    assert 0.01 < abs(want['phi_d']) < TILT and 0.01 < abs(want['theta_d']) < TILT
    # phi_d = asin(Ux sin psi - Uy cos psi), theta_d = asin((Ux cos psi + Uy sin psi)/cos phi_d)
    ux, uy, psi = want['ux'], want['uy'], STATE['psi']
    assert math.isclose(math.sin(want['phi_d']), ux * math.sin(psi) - uy * math.cos(psi),
                        rel_tol=1e-12)
    assert math.isclose(math.sin(want['theta_d']) * math.cos(want['phi_d']),
                        ux * math.cos(psi) + uy * math.sin(psi), rel_tol=1e-12)


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('kind', KINDS)
def test_attitude_and_yaw_laws(frame, kind):
    controller, _ = run(frame, kind)
    want = spec_smc(AIRFRAMES[frame], kind, state(), REF, OMEGA_BAR)
    assert_all_close(controller.telemetry()['demand'], want['demand'], 'demand')


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('kind', KINDS)
def test_gyroscopic_cancellation(frame, kind):
    """U2, U3 cancel a3 Ob x4 and a6 Ob x2: the Ob-dependent part is Jr Ob q/d, -Jr Ob p/d."""
    a = AIRFRAMES[frame]
    with_ob, _ = run(frame, kind, ob=OMEGA_BAR)
    without, _ = run(frame, kind, ob=0.0)
    d_u = [g - h for g, h in zip(with_ob.telemetry()['demand'], without.telemetry()['demand'])]
    jr, d = a['rotor_inertia'], a['arm_length']
    # -a3 Ob q / b1 = (Jr/Ix) Ob q / (d/Ix); -a6 Ob p / b2 = -(Jr/Iy) Ob p / (d/Iy).
    # A difference of two O(1) numbers, so relative 1e-9 rather than 1e-12.
    assert math.isclose(d_u[1], jr * OMEGA_BAR * STATE['q'] / d, rel_tol=1e-9)
    assert math.isclose(d_u[2], -jr * OMEGA_BAR * STATE['p'] / d, rel_tol=1e-9)
    assert d_u[0] == 0.0 and d_u[3] == 0.0


@pytest.mark.parametrize('frame', FRAMES)
def test_sign_for_smc_and_tanh_for_smc_nn(frame):
    a = AIRFRAMES[frame]
    smc, _ = run(frame, 'smc')
    smc_nn, _ = run(frame, 'smc_nn')
    s1 = smc.telemetry()['surfaces'][0]
    g1 = a['mass'] / (math.cos(STATE['phi']) * math.cos(STATE['theta']))
    # The altitude channel alone sees only sigma change: U1 differs by g1 eps1 (sign - tanh).
    diff = smc.telemetry()['demand'][0] - smc_nn.telemetry()['demand'][0]
    assert math.isclose(diff, g1 * EPS0[0] * (sign(s1) - math.tanh(s1)), rel_tol=1e-9)


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('kind', KINDS)
def test_rotor_speeds_and_the_next_omega_bar(frame, kind):
    controller, speeds = run(frame, kind)
    want = spec_smc(AIRFRAMES[frame], kind, state(), REF, OMEGA_BAR)['speeds']
    assert_all_close(speeds, want, 'speeds')
    w1, w2, w3, w4 = want
    assert math.isclose(controller.omega_bar, w1 - w2 + w3 - w4, rel_tol=1e-9)


@pytest.mark.parametrize('frame', FRAMES)
def test_smc_keeps_its_gains(frame):
    controller, _ = run(frame, 'smc')
    assert controller.telemetry()['gains'] == EPS0 + W0


@pytest.mark.parametrize('frame', FRAMES)
def test_smc_nn_adaptation_step(frame):
    a = AIRFRAMES[frame]
    controller, _ = run(frame, 'smc_nn')
    want = spec_smc(a, 'smc_nn', state(), REF, OMEGA_BAR)
    assert want['gains'] == want['raw_gains']  # inside the bounds: no projection here
    assert all(abs(g - g0) > 1e-9 for g, g0 in zip(want['gains'], EPS0 + W0))
    assert_all_close(controller.telemetry()['gains'], want['gains'], 'gains')


@pytest.mark.parametrize('frame', FRAMES)
def test_smc_nn_continuous_adaptation_uses_the_control_period(frame):
    a = AIRFRAMES[frame]
    controller, _ = run(frame, 'smc_nn', adaptation='continuous')
    # The continuous law integrated over one period: eta becomes eta * period.
    want = spec_smc(a, 'smc_nn', state(), REF, OMEGA_BAR, eta=(ETA * PERIOD,) * 4)
    assert_all_close(controller.telemetry()['gains'], want['gains'], 'gains')


@pytest.mark.parametrize('frame', FRAMES)
def test_smc_nn_projection_bounds(frame):
    a = AIRFRAMES[frame]
    eta = (10.0, 10.0, 10.0, 10.0)
    # With eta = 10 the raw steps are eps ~ (3.6-4.0, 2.02-2.03, 2.01-2.02, 2.004) and
    # w ~ (40.00001, 10.004-10.006, 10.003-10.007, 15.001): these bounds cut some of each
    # from above and from below and leave others inside (checked below).
    bounds = {'eps_min': 2.01, 'eps_max': 2.05, 'w_min': 10.006, 'w_max': 39.9}
    controller, _ = run(frame, 'smc_nn', eta_z=10.0, eta_phi=10.0, eta_theta=10.0,
                        eta_psi=10.0, **bounds)
    want = spec_smc(a, 'smc_nn', state(), REF, OMEGA_BAR, eta=eta,
                    eps_bounds=(bounds['eps_min'], bounds['eps_max']),
                    w_bounds=(bounds['w_min'], bounds['w_max']))
    raw, got = want['raw_gains'], want['gains']
    # The chosen bounds do bite, from above and from below.
    assert any(r > bounds['eps_max'] for r in raw[:4])
    assert any(r < bounds['eps_min'] for r in raw[:4])
    assert any(r > bounds['w_max'] for r in raw[4:]) and any(r < bounds['w_min'] for r in raw[4:])
    assert any(r == g for r, g in zip(raw[:4], got[:4]))
    assert any(r == g for r, g in zip(raw[4:], got[4:]))
    assert_all_close(controller.telemetry()['gains'], got, 'gains')


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('kind', KINDS)
def test_cos_floor_when_tipped_over(frame, kind):
    """Ours (README): cos(phi) cos(theta) is floored at 0.1 in m/(cos phi cos theta)."""
    a = AIRFRAMES[frame]
    x = state(phi=1.5, theta=0.1)
    assert math.cos(1.5) * math.cos(0.1) < COS_FLOOR
    controller, _ = run(frame, kind, x=x)
    want = spec_smc(a, kind, x, REF, OMEGA_BAR)
    assert want['g1'] == a['mass'] / COS_FLOOR
    assert_all_close(controller.telemetry()['demand'], want['demand'], 'demand')


@pytest.mark.parametrize('frame', FRAMES)
@pytest.mark.parametrize('kind', KINDS)
def test_thrust_floor_and_tilt_limit_in_the_position_loop(frame, kind):
    """Ours (README): U1 clipped to [0.1 m g, 4 Kp w_max^2] divides Ux, Uy; angles to 35 deg."""
    a = AIRFRAMES[frame]
    # High above a reference that also lies far off in x: U1 < 0.1 m g and Ux is large.
    x = state(z=9.0, vz=1.5)
    ref = Reference((3.0, 0.1, 2.0), REF.velocity, REF.acceleration, REF.yaw, REF.yaw_rate,
                    REF.yaw_acceleration)
    controller, _ = run(frame, kind, x=x, ref=ref)
    want = spec_smc(a, kind, x, ref, OMEGA_BAR)
    _, _, floor = rotor_limits(a)
    assert want['demand'][0] < floor and want['thrust'] == floor
    assert TILT in (abs(want['phi_d']), abs(want['theta_d']))
    tele = controller.telemetry()
    assert_all_close(tele['attitude'], (want['phi_d'], want['theta_d'], 0.0, 0.0), 'attitude')
    # The demand keeps the unclipped U1 (the mixer clips it to [0, max] afterwards).
    assert_all_close(tele['demand'], want['demand'], 'demand')


@pytest.mark.parametrize('kind', KINDS)
def test_yaw_error_is_wrapped(kind):
    """The code wraps e_psi to [-pi, pi) (a choice beyond SPEC's e = r - y)."""
    x = state(psi=3.0)
    ref = REF._replace(yaw=-3.0)
    controller, _ = run('asymmetric', kind, x=x, ref=ref)
    e_psi = controller.telemetry()['errors'][3]
    assert math.isclose(e_psi, 2.0 * math.pi - 6.0, rel_tol=1e-12)
    want = spec_smc(ASYMMETRIC, kind, x, ref, OMEGA_BAR)
    assert_all_close(controller.telemetry()['demand'], want['demand'], 'demand')


# --- PID baseline --------------------------------------------------------------------------

def spec_pid(a, x, ref, ob):
    """
    Return one PID sample computed by hand.

    docs/model.md, "PID baseline": PID on position with acceleration feedforward, then a
    feedback-linearised PD on attitude and yaw; shared desired angles, filter, mixer.
    """
    c = coefficients(a)
    m, g = a['mass'], a['gravity']
    phi, p, theta, q, psi, r, px, vx, py, vy, pz, vz = x
    errors = [d - v for d, v in zip(ref.position, (px, py, pz))]
    rates = [d - v for d, v in zip(ref.velocity, (vx, vy, vz))]
    integral = [clip(0.0 + e * PERIOD, -PID_I_LIMIT, PID_I_LIMIT) for e in errors]
    drag = (a['kftx'], a['kfty'], a['kftz'])
    acc = [ad + PID_KP * e + PID_KD * v + PID_KI * i + k / m * vel
           for ad, e, v, i, k, vel in zip(ref.acceleration, errors, rates, integral, drag,
                                          (vx, vy, vz))]
    u1 = m * (acc[2] + g) / max(math.cos(phi) * math.cos(theta), COS_FLOOR)
    _, thrust_max, thrust_min = rotor_limits(a)
    thrust = clip(u1, thrust_min, thrust_max)
    phi_d, theta_d = desired_angles(m * acc[0] / thrust, m * acc[1] / thrust, psi)
    # Fresh filter: (c, c', c'') = (0, 0, wn^2 d).
    u2 = (WN ** 2 * phi_d + PID_ATT_KP * (0.0 - phi) + PID_ATT_KD * (0.0 - p)
          - c['a1'] * q * r - c['a2'] * p ** 2 - c['a3'] * ob * q) / c['b1']
    u3 = (WN ** 2 * theta_d + PID_ATT_KP * (0.0 - theta) + PID_ATT_KD * (0.0 - q)
          - c['a4'] * p * r - c['a5'] * q ** 2 - c['a6'] * ob * p) / c['b2']
    e_psi = wrap(ref.yaw - psi)
    u4 = (ref.yaw_acceleration + PID_ATT_KP * e_psi + PID_ATT_KD * (ref.yaw_rate - r)
          - c['a7'] * p * q - c['a8'] * r ** 2) / c['b3']
    return {'demand': (u1, u2, u3, u4), 'attitude': (phi_d, theta_d, 0.0, 0.0),
            'errors': (errors[2], -phi, -theta, e_psi, errors[0], errors[1]),
            'speeds': spec_inverse_mixer(a, u1, u2, u3, u4)}


@pytest.mark.parametrize('frame', FRAMES)
def test_pid_laws(frame):
    a = AIRFRAMES[frame]
    controller, speeds = run(frame, 'pid')
    want = spec_pid(a, state(), REF, OMEGA_BAR)
    tele = controller.telemetry()
    assert_all_close(tele['demand'], want['demand'], 'demand')
    assert_all_close(tele['attitude'], want['attitude'], 'attitude')
    assert_all_close(tele['errors'], want['errors'], 'errors')
    assert_all_close(speeds, want['speeds'], 'speeds')
    assert tele['gains'] == ()


@pytest.mark.parametrize('frame', FRAMES)
def test_pid_gyroscopic_cancellation(frame):
    a = AIRFRAMES[frame]
    with_ob, _ = run(frame, 'pid', ob=OMEGA_BAR)
    without, _ = run(frame, 'pid', ob=0.0)
    d_u = [g - h for g, h in zip(with_ob.telemetry()['demand'], without.telemetry()['demand'])]
    jr, d = a['rotor_inertia'], a['arm_length']
    # A difference of two O(1) numbers: relative 1e-9.
    assert math.isclose(d_u[1], jr * OMEGA_BAR * STATE['q'] / d, rel_tol=1e-9)
    assert math.isclose(d_u[2], -jr * OMEGA_BAR * STATE['p'] / d, rel_tol=1e-9)
