"""
The plant beyond the pinned physics: gusts, noise, lag, wind, retune, batches, ground.

Written for the mutation run (docs/mutation.md) but ordinary fast tests. The gust
and noise streams are reproduced from their documented design (one numpy
generator per world seeded by ``[seed, stream]``, standard normals drawn row by
row; a first-order Gauss-Markov gust per axis, docs/model.md), never from numbers
the code printed.
"""

import math

import numpy as np
import pytest
from quad_smc_nn.core.model import ground_contact
from quad_smc_nn.core.ops import ARRAY
from quad_smc_nn.core.params import DisturbanceParams, FlightDiverged, SimParams, VehicleParams
from quad_smc_nn.core.plant import Quadrotor
from quad_smc_nn.core.state import PHI, Z_DOT

VEHICLE = VehicleParams()
H = 1e-3  # the default physics step (1 kHz)
GUST_STREAM, NOISE_STREAM = 1, 2  # the stream ids of the generator seeds


def normals(seed, stream, dims, rows):
    """Return the first ``rows`` rows of standard normals of one world's stream."""
    return np.random.default_rng([seed, stream]).standard_normal((rows, dims))


def hovering(**disturbance):
    """Return a plant 50 m up, rotors at hover speed, ground off."""
    plant = Quadrotor(VEHICLE, SimParams(initial_z=50.0, ground=False),
                      DisturbanceParams(**disturbance))
    plant.command((VEHICLE.hover_speed,) * 4)
    return plant


# --- Gusts and noise -----------------------------------------------------------------------

@pytest.mark.parametrize('std, tau, seed', [(0.7, 0.3, 5), (2.5, 0.02, 11)])
def test_gust_is_a_gauss_markov_process_of_the_worlds_own_stream(std, tau, seed):
    plant = hovering(gust_std=std, gust_time_constant=tau, seed=seed, wind_x=0.2)
    decay = math.exp(-H / tau)
    gain = std * math.sqrt(1.0 - decay * decay)  # keeps the stationary spread at std
    n = normals(seed, GUST_STREAM, 3, 8)
    gust = np.zeros(3)
    for k in range(8):
        plant.step()
        gust = decay * gust + gain * n[k]
        assert plant.gust == pytest.approx(tuple(gust), rel=1e-12, abs=0.0)
        assert plant.external_force() == pytest.approx((0.2 + gust[0], gust[1], gust[2]),
                                                       rel=1e-12)
    assert plant.time == pytest.approx(8 * H, rel=1e-12)


def test_the_gust_force_accelerates_the_vehicle():
    plant = hovering(gust_std=0.7, gust_time_constant=0.3, seed=5)
    decay = math.exp(-H / 0.3)
    first = 0.7 * math.sqrt(1.0 - decay * decay) * normals(5, GUST_STREAM, 3, 1)[0]
    plant.step()
    # Level, at rest, thrust = weight: one step of F/m (drag acts on the tiny v only).
    for axis, index in zip(range(3), (7, 9, 11)):
        assert plant.state[index] == pytest.approx(first[axis] / VEHICLE.mass * H, rel=1e-6)


def test_sensor_noise_is_the_worlds_own_stream_with_one_std_per_kind():
    stds = {'noise_angle': 0.01, 'noise_rate': 0.02, 'noise_position': 0.03,
            'noise_velocity': 0.04}
    plant = hovering(seed=9, **stds)
    truth = list(plant.state)
    per_state = [0.01, 0.02] * 3 + [0.03, 0.04] * 3  # (angle, rate) x 3, (pos, vel) x 3
    n = normals(9, NOISE_STREAM, 12, 3)
    for k in range(3):
        got = plant.measure()
        want = [x + s * e for x, s, e in zip(truth, per_state, n[k])]
        assert got == pytest.approx(want, rel=1e-12, abs=1e-15)
    assert plant.state == truth


# --- Rotors --------------------------------------------------------------------------------

def test_motor_lag_moves_a_fraction_each_step_without_overshoot():
    tau = 0.05
    plant = Quadrotor(VEHICLE, SimParams(motor_time_constant=tau), DisturbanceParams())
    plant.command((400.0,) * 4)
    lag = 1.0 - math.exp(-H / tau)
    w = 0.0
    for _ in range(3):
        plant.step()
        w += lag * (400.0 - w)
        assert plant.rotor_speeds == pytest.approx((w,) * 4, rel=1e-12)
        assert 0.0 < plant.rotor_speeds[0] < 400.0
        assert plant.inputs[0] == pytest.approx(4 * VEHICLE.thrust_coefficient * w * w)


def test_step_defaults_to_one_physics_step():
    plant = Quadrotor(VEHICLE, SimParams(), DisturbanceParams())
    plant.step()
    assert plant.steps == 1 and plant.time == H


# --- Wind and retune -----------------------------------------------------------------------

@pytest.mark.parametrize('axis', ['x', 'y', 'z'])
def test_a_constant_wind_along_one_axis_pushes_along_it(axis):
    plant = hovering(**{'wind_' + axis: 2.0})
    plant.step(100)
    index = {'x': 7, 'y': 9, 'z': 11}[axis]
    assert plant.state[index] == pytest.approx(2.0 / VEHICLE.mass * 0.1, rel=1e-3)
    others = [i for i in (7, 9, 11) if i != index]
    assert all(abs(plant.state[i]) < 1e-12 for i in others)


def test_retune_changes_the_paper_gains_and_the_wind_of_a_running_plant():
    plant = hovering()
    plant.step(10)
    assert plant.external_force() == (0.0, 0.0, 0.0)
    plant.retune(DisturbanceParams(gain_a=0.1, gain_b=0.2, gain_c=0.3, gain_d=0.4,
                                   wind_y=-1.5))
    assert plant.gains == (0.1, 0.2, 0.3, 0.4)
    assert plant.external_force() == (0.0, -1.5, 0.0)
    vy = plant.state[9]
    plant.step(100)
    assert plant.state[9] - vy == pytest.approx(-1.5 / VEHICLE.mass * 0.1, rel=1e-3)
    plant.retune(DisturbanceParams())
    vy = plant.state[9]
    plant.step(100)
    assert plant.external_force() == (0.0, 0.0, 0.0)
    # Only the linear drag is left: vy decays as exp(-Kfty t / m).
    decay = math.exp(-VEHICLE.kfty / VEHICLE.mass * 0.1)
    assert plant.state[9] == pytest.approx(vy * decay, rel=1e-9)


def test_retuned_paper_gains_act_as_if_the_plant_had_been_built_with_them():
    gains = DisturbanceParams(gain_a=0.8, gain_b=0.8, gain_c=0.8, gain_d=0.8)
    retuned, built = hovering(), hovering(**{f'gain_{k}': 0.8 for k in 'abcd'})
    for plant in (retuned, built):
        plant.state[0], plant.state[2], plant.state[4] = 0.1, -0.05, 0.3  # tilted, turned
    retuned.retune(gains)
    retuned.step(50)
    built.step(50)
    assert retuned.state == built.state
    retuned.retune(DisturbanceParams())  # and off again: the forcing stops
    undisturbed = hovering()
    undisturbed.state, undisturbed.steps = list(retuned.state), retuned.steps
    retuned.step(50)
    undisturbed.step(50)
    assert retuned.state == undisturbed.state


def test_retune_and_a_mismatched_batch_are_refused_with_a_reason():
    batch = Quadrotor([VEHICLE] * 2, SimParams(), [DisturbanceParams()] * 2)
    with pytest.raises(ValueError, match='^retune one world at a time$'):
        batch.retune(DisturbanceParams())
    with pytest.raises(ValueError, match='^one disturbance per vehicle is needed$'):
        Quadrotor([VEHICLE] * 2, SimParams(), [DisturbanceParams()] * 3)


# --- Reset ---------------------------------------------------------------------------------

def test_reset_puts_the_vehicle_at_rest_at_the_given_height():
    plant = hovering(gust_std=0.5)
    plant.step(20)
    plant.reset(initial_z=2.5)
    assert plant.state == [0.0] * 10 + [2.5, 0.0]
    assert plant.steps == 0 and plant.time == 0.0
    assert plant.rotor_speeds == (0.0,) * 4 and plant.rotor_command == (0.0,) * 4
    assert plant.gust == (0.0,) * 3 and plant.inputs == (0.0,) * 5
    plant.reset()
    assert plant.state[10] == 50.0  # the sim's initial_z


def test_a_fresh_batch_has_one_array_element_per_world_everywhere():
    batch = Quadrotor([VEHICLE] * 3, SimParams(initial_z=1.5), [DisturbanceParams()] * 3)
    for value in (*batch.state, *batch.rotor_speeds, *batch.rotor_command, *batch.gust):
        assert isinstance(value, np.ndarray) and value.shape == (3,)
    assert np.array_equal(batch.state[10], [1.5] * 3)
    assert all(len(group) == n for group, n in ((batch.rotor_command, 4), (batch.gust, 3)))


# --- Batches equal single worlds -----------------------------------------------------------

def _worlds():
    vehicles = [VEHICLE, VEHICLE.updated(mass=1.6, ixx=0.011, izz=0.03, kftx=1e-3),
                VEHICLE.updated(arm_length=0.3, thrust_coefficient=9e-6)]
    disturbances = [
        DisturbanceParams(gain_a=0.8, gain_b=0.8, gain_c=0.8, gain_d=0.8, seed=1),
        DisturbanceParams(gust_std=0.4, gust_time_constant=0.2, noise_position=0.01,
                          noise_angle=0.002, mass_mismatch=0.2, inertia_mismatch=-0.1, seed=2),
        DisturbanceParams(wind_y=0.5, noise_rate=0.05, noise_velocity=0.02, seed=3,
                          payload_mass=0.3, payload_time=0.01),
    ]
    return vehicles, disturbances


def test_batched_plant_equals_its_worlds_flown_alone():
    vehicles, disturbances = _worlds()
    sim = SimParams(motor_time_constant=0.01)
    batch = Quadrotor(vehicles, sim, disturbances)
    singles = [Quadrotor(v, sim, d) for v, d in zip(vehicles, disturbances)]
    # World 0 drops onto the ground (rotors off), the others climb and turn.
    commands = [(0.0,) * 4, (900.0, 760.0, 910.0, 770.0), (850.0, 790.0, 840.0, 800.0)]
    for i, single in enumerate(singles):
        assert [v[i] for v in batch.state] == single.state
    for sample in range(6):
        batch.command(tuple(np.array(c) for c in zip(*commands)))
        measured = batch.measure()
        for i, single in enumerate(singles):
            single.command(commands[i])
            assert np.allclose([m[i] for m in measured], single.measure(), rtol=1e-12, atol=0.0)
        batch.step(20)
        for i, single in enumerate(singles):
            single.step(20)
            assert np.allclose([v[i] for v in batch.state], single.state, rtol=1e-10,
                               atol=1e-12), (sample, i)
            assert np.allclose([u[i] for u in batch.inputs], single.inputs, rtol=1e-12)
            assert np.allclose([d[i] for d in batch.disturbance()], single.disturbance(),
                               rtol=1e-10, atol=1e-15)
    assert batch.state[10][0] == 0.0 < batch.state[10][1]  # one landed, one flies


def test_a_batch_of_mixed_rotor_lags_equals_each_world_in_a_batch_of_its_own():
    vehicles, disturbances = _worlds()
    sim = SimParams(initial_z=1.0)
    taus = [0.0, 0.02, 0.05]
    batch = Quadrotor(vehicles, sim, disturbances, taus)
    alone = [Quadrotor([v], sim, [d], [tau]) for v, d, tau in zip(vehicles, disturbances, taus)]
    floats = [Quadrotor(v, sim.updated(motor_time_constant=tau), d)
              for v, d, tau in zip(vehicles, disturbances, taus)]
    commands = [(900.0, 760.0, 910.0, 770.0), (850.0, 790.0, 840.0, 800.0), (820.0,) * 4]
    for sample in range(8):
        batch.command(tuple(np.array(c) for c in zip(*commands)))
        for i, (one, single) in enumerate(zip(alone, floats)):
            one.command(tuple(np.array([c]) for c in commands[i]))
            single.command(commands[i])
        batch.step(2 - sample % 2)
        for i, (one, single) in enumerate(zip(alone, floats)):
            one.step(2 - sample % 2)
            single.step(2 - sample % 2)
            # Bit for bit against its own batch: a world's company does not change it.
            assert [v[i] for v in batch.state] == [v[0] for v in one.state], (sample, i)
            assert [w[i] for w in batch.rotor_speeds] == [w[0] for w in one.rotor_speeds]
            assert np.allclose([v[i] for v in batch.state], single.state, rtol=1e-10, atol=1e-12)
            assert np.allclose([w[i] for w in batch.rotor_speeds], single.rotor_speeds,
                               rtol=1e-12)
        # The prompt world spins at its command, even where w + (wc - w) would round.
        assert [w[0] for w in batch.rotor_speeds] == list(commands[0])
        commands = [tuple(w * 1.01 for w in c) for c in commands]
        commands[0] = (0.1,) * 4 if sample % 2 == 0 else (900.0,) * 4
    assert batch.rotor_speeds[0][1] < commands[1][0] / 1.01  # lagged: not there yet
    with pytest.raises(ValueError, match='motor time constant'):
        Quadrotor(vehicles, sim, disturbances, taus[:2])


# --- Ground contact ------------------------------------------------------------------------

def test_a_step_that_ends_exactly_on_the_ground_is_not_a_contact():
    old = [0.1, 0.2, 0.0, 0.0, 0.3, 0.0, 1.0, 0.5, 2.0, -0.5, 0.01, -10.0]
    new = [0.1, 0.2, 0.0, 0.0, 0.3, 0.0, 1.001, 0.5, 1.999, -0.5, 0.0, -10.0]
    assert ground_contact(new, old) is new


def test_batched_ground_contact_holds_only_the_worlds_below_the_ground():
    old = [np.array([0.1, 0.2]), np.array([0.5, 0.6]), np.array([0.0, 0.1]),
           np.array([0.3, 0.2]), np.array([1.0, 1.1]), np.array([0.2, 0.3]),
           np.array([1.0, 2.0]), np.array([0.4, 0.4]), np.array([3.0, 4.0]),
           np.array([0.2, 0.2]), np.array([0.01, 0.5]), np.array([-2.0, -1.0])]
    new = [v + 0.001 for v in old]
    new[10] = np.array([-0.001, 0.499])
    got = ground_contact(new, old, ARRAY)
    held = [old[0][0], 0.0, old[2][0], 0.0, old[4][0], 0.0, old[6][0], 0.0, old[8][0], 0.0,
            0.0, 0.0]
    assert [float(v[0]) for v in got] == held
    assert [float(v[1]) for v in got] == [float(v[1]) for v in new]


# --- A state that stops being finite (the sim node's step) ------------------------------------

DIVERGED = r'^the flight diverged \(its state is no longer finite\) after t = 0\.004 s$'


def test_step_finite_steps_a_finite_state_as_step_does():
    checked, plain = (Quadrotor(VehicleParams(), SimParams(), DisturbanceParams())
                      for _ in range(2))
    for plant in (checked, plain):
        plant.command((600.0, 610.0, 600.0, 590.0))
    checked.step_finite(40)
    plain.step(40)
    assert checked.state == plain.state and checked.time == plain.time


def test_step_finite_names_an_overflow_that_raised_no_error():
    plant = Quadrotor(VehicleParams(), SimParams(), DisturbanceParams())
    plant.step_finite(4)
    plant.state[Z_DOT] = 1e308  # RK4's sums overflow to inf, and float + raises nothing
    with pytest.raises(FlightDiverged, match=DIVERGED):
        plant.step_finite(1)


def test_step_finite_names_the_math_error_of_an_infinite_state():
    plant = Quadrotor(VehicleParams(), SimParams(), DisturbanceParams())
    plant.step_finite(4)
    plant.state[PHI] = math.inf  # math.cos(inf) raises ValueError
    with pytest.raises(FlightDiverged, match=DIVERGED):
        plant.step_finite(1)
