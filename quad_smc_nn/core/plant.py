"""
The simulated vehicle: model, rotors, disturbances and sensors over time.

One :class:`Quadrotor` is either one world (parameters given as single objects,
state components are floats) or a batch of worlds (parameters given as
sequences, components are arrays). ``quad_sim_node`` and the offline simulators
drive the same class through :meth:`Quadrotor.command` and :meth:`Quadrotor.step`.
"""

import math
from typing import Sequence

import numpy as np
from quad_smc_nn.core.model import Coefficients, ground_contact, mix, rk4_step
from quad_smc_nn.core.ops import ARRAY, is_batch, SCALAR
from quad_smc_nn.core.params import FlightDiverged, SimParams
from quad_smc_nn.core.state import (PHI, PSI, PSI_DOT, STATE_SIZE, THETA, X, X_DOT, Y, Y_DOT, Z,
                                    Z_DOT)

GUST_STREAM, NOISE_STREAM = 1, 2


class NormalStream:
    """
    Independent, reproducible standard normals per world, drawn in blocks.

    Each world owns its generator (seeded by its own seed and the stream id), so
    a world draws the same numbers whether it flies alone or in a batch.
    """

    def __init__(self, seeds: Sequence[int], stream: int, dims: int, batched: bool,
                 block: int = 1000):
        self._generators = [np.random.default_rng([int(s), stream]) for s in seeds]
        self._dims, self._block, self._batched = dims, block, batched
        self._buffer, self._next = None, block

    def draw(self):
        """Return the next ``dims`` normals (floats, or arrays over the worlds)."""
        if self._next == self._block:
            draws = [g.standard_normal((self._block, self._dims)) for g in self._generators]
            self._buffer = np.stack(draws, axis=-1) if self._batched else draws[0].tolist()
            self._next = 0
        row = self._buffer[self._next]
        self._next += 1
        return row


class Quadrotor:
    """Plant: RK4 physics, rotor limits and lag, ground, disturbances, noisy sensing."""

    def __init__(self, vehicle, sim: SimParams, disturbance, motor_time_constants=None):
        """
        Build one world (parameters as single objects) or a batch (sequences).

        ``motor_time_constants`` (a batch only): one rotor lag per world instead of
        ``sim.motor_time_constant``; worlds without lag apply their commands at once,
        exactly as in a batch of their own.
        """
        self.batched = is_batch(vehicle)
        vehicles = list(vehicle) if self.batched else [vehicle]
        disturbances = list(disturbance) if is_batch(disturbance) else [disturbance] * len(
            vehicles)
        if len(disturbances) != len(vehicles):
            raise ValueError('one disturbance per vehicle is needed')
        self.worlds = len(vehicles)
        self.ops = ARRAY if self.batched else SCALAR
        self.sim = sim
        self.dt = sim.physics_step
        plants = [v.scaled(1.0 + d.mass_mismatch, 1.0 + d.inertia_mismatch)
                  for v, d in zip(vehicles, disturbances)]
        self.coefficients = Coefficients.stack(plants) if self.batched else Coefficients.of(
            plants[0])
        col = self.ops.column
        self.inertia = tuple(col([getattr(p, k) for p in plants]) for k in ('ixx', 'iyy', 'izz'))
        self._mass = col([p.mass for p in plants])
        self._payload_mass = col([d.payload_mass for d in disturbances])
        self._payload_time = col([d.payload_time for d in disturbances])
        self._has_payload = any(d.payload_mass > 0.0 for d in disturbances)
        self.gains = tuple(col([getattr(d, 'gain_' + k) for d in disturbances]) for k in 'abcd')
        self._forced = any(getattr(d, 'gain_' + k) for d in disturbances for k in 'abcd')
        self._wind = tuple(col([getattr(d, 'wind_' + k) for d in disturbances]) for k in 'xyz')
        self._gust_std = col([d.gust_std for d in disturbances])
        self._gust_decay = col([math.exp(-self.dt / d.gust_time_constant) for d in disturbances])
        self._has_wind = any(d.wind_x or d.wind_y or d.wind_z or d.gust_std for d in disturbances)
        self._has_gust = any(d.gust_std > 0.0 for d in disturbances)
        std = [(d.noise_angle, d.noise_rate) * 3 + (d.noise_position, d.noise_velocity) * 3
               for d in disturbances]
        self._noise_std = [col(column) for column in zip(*std)]
        self._has_noise = any(d.has_noise for d in disturbances)
        seeds = [d.seed for d in disturbances]
        self._gust_stream = NormalStream(seeds, GUST_STREAM, 3, self.batched)
        self._noise_stream = NormalStream(seeds, NOISE_STREAM, STATE_SIZE, self.batched)
        taus = [sim.motor_time_constant] * self.worlds if motor_time_constants is None else list(
            motor_time_constants)
        if len(taus) != self.worlds or (not self.batched and motor_time_constants is not None):
            raise ValueError('one motor time constant per world of a batch is needed')
        lags = [1.0 if tau == 0.0 else 1.0 - math.exp(-self.dt / tau) for tau in taus]
        instant = [lag == 1.0 for lag in lags]  # worlds that apply their commands at once
        self._lagged, self._prompt = not all(instant), any(instant)
        self._lag = col(lags)
        self._instant = np.array(instant) if self.batched else instant[0]
        self.reset()

    def reset(self, initial_z=None):
        """Put the vehicle at rest at (0, 0, initial_z), rotors stopped, time zero."""
        zero = np.zeros(self.worlds) if self.batched else 0.0
        # A batch keeps its state as one (12, worlds) array: row i is component i.
        self.state = np.zeros((STATE_SIZE, self.worlds)) if self.batched else [zero] * STATE_SIZE
        self.state[Z] = zero + (self.sim.initial_z if initial_z is None else initial_z)
        self.rotor_speeds = (zero,) * 4
        self.rotor_command = (zero,) * 4
        self.gust = (zero,) * 3
        self.steps = 0
        self._inputs = mix(*self.rotor_speeds, self.coefficients)

    def start_on(self, reference):
        """Put the vehicle at a reference's position, velocity, yaw and yaw rate, hovering."""
        zero = np.zeros(self.worlds) if self.batched else 0.0
        position, velocity = reference[0], reference[1]
        for index, value in zip((X, Y, Z), position):
            self.state[index] = zero + value
        for index, value in zip((X_DOT, Y_DOT, Z_DOT), velocity):
            self.state[index] = zero + value
        self.state[PSI], self.state[PSI_DOT] = zero + reference[3], zero + reference[4]
        c = self.coefficients
        hover = self.ops.sqrt(self._mass * c.gravity / (4.0 * c.kp))
        self.rotor_speeds = self.rotor_command = (zero + hover,) * 4
        self._inputs = mix(*self.rotor_speeds, c)

    @property
    def time(self) -> float:
        """Return the sim time in seconds, an exact multiple of the physics step."""
        return self.steps * self.dt

    @property
    def inputs(self):
        """Return (U1, U2, U3, U4, Omega_bar) of the applied rotor speeds."""
        return self._inputs

    def command(self, speeds):
        """Take rotor speed commands in rad/s, clipped to [0, w_max]."""
        top = self.coefficients.rotor_speed_max
        clip = self.ops.clip
        self.rotor_command = tuple(clip(w, 0.0, top) for w in speeds)
        if not self._lagged:
            self.rotor_speeds = self.rotor_command
        elif self._prompt:  # a batch of lagged and prompt worlds
            where, instant = self.ops.where, self._instant
            self.rotor_speeds = tuple(where(instant, wc, w)
                                      for w, wc in zip(self.rotor_speeds, self.rotor_command))
        else:
            return
        self._inputs = mix(*self.rotor_speeds, self.coefficients)

    def retune(self, disturbance):
        """Change the paper's gains A..D and the constant wind of a running one-world plant."""
        if self.batched:
            raise ValueError('retune one world at a time')
        self.gains = tuple(getattr(disturbance, 'gain_' + k) for k in 'abcd')
        self._forced = any(self.gains)
        self._wind = (disturbance.wind_x, disturbance.wind_y, disturbance.wind_z)
        self._has_wind = self._has_gust or any(self._wind)

    def mass_at(self, t):
        """Plant mass at sim time t (the payload step adds its mass)."""
        if not self._has_payload:
            return self._mass
        return self._mass + self.ops.where(t >= self._payload_time, self._payload_mass, 0.0)

    def external_force(self):
        """Wind force (N) on the vehicle now: constant part plus gust, world frame."""
        return tuple(w + g for w, g in zip(self._wind, self.gust))

    def step_finite(self, count: int = 1):
        """:meth:`step` one world; a state no longer finite raises :class:`FlightDiverged`."""
        t = self.time
        try:
            self.step(count)
        except (ValueError, OverflowError):  # only a non-finite state makes RK4's math raise
            raise FlightDiverged.after(t) from None
        if not math.isfinite(sum(self.state)):  # or it overflowed to inf or nan
            raise FlightDiverged.after(t)

    def step(self, count: int = 1):
        """Advance the physics by ``count`` fixed steps."""
        c, ops, h = self.coefficients, self.ops, self.dt
        # Zero terms are left out (adding them would change no value).
        gains = self.gains if self._forced else None
        lagged, ground, windy = self._lagged, self.sim.ground, self._has_wind
        inv_mass, external = 1.0 / self._mass, None
        gust_gain = self._gust_std * ops.sqrt(1.0 - self._gust_decay ** 2)
        x, steps = self.state, self.steps
        for _ in range(count):
            t = steps * h
            if lagged:
                lag = self._lag
                # Prompt worlds of a mixed batch (lag 1) already spin at their command.
                self.rotor_speeds = tuple(w + lag * (wc - w)
                                          for w, wc in zip(self.rotor_speeds, self.rotor_command))
                self._inputs = mix(*self.rotor_speeds, c)
            if self._has_payload:
                inv_mass = 1.0 / self.mass_at(t)
            if self._has_gust:
                self._advance_gust(gust_gain)
            if windy:
                external = tuple(f * inv_mass for f in self.external_force())
            new = rk4_step(x, t, h, self._inputs, c, inv_mass, gains, external, ops)
            x = ground_contact(new, x, ops) if ground else new
            steps += 1
        self.state, self.steps = x, steps

    def _advance_gust(self, gain):
        n, a = self._gust_stream.draw(), self._gust_decay
        self.gust = tuple(a * g + gain * ni for g, ni in zip(self.gust, n))

    def step_gusts(self, count: int = 1):
        """Advance the gust force alone by ``count`` physics steps, as :meth:`step` does."""
        gain = self._gust_std * self.ops.sqrt(1.0 - self._gust_decay ** 2)
        for _ in range(count):
            self._advance_gust(gain)

    def measure(self):
        """Return the state as the sensors see it (with noise where it is on)."""
        if not self._has_noise:
            return list(self.state)
        n = self._noise_stream.draw()
        return [x + s * ni for x, s, ni in zip(self.state, self._noise_std, n)]

    def disturbance(self):
        """Return (fs1, fs2, fs3, fs4, Fx, Fy, Fz) acting now (eqs. 33-34 and wind)."""
        t, x = self.time, self.state
        a, b, cc, d = self.gains
        forces = self.external_force()
        # eqs. 33-34 with the paper's literal state indices x1 = phi, x5 = psi, x3 = theta.
        return (a * x[PHI] * math.sin(t), b * x[PHI] * math.cos(t),
                cc * x[PSI] * math.cos(2.0 * t), d * x[THETA] * math.sin(2.0 * t)) + forces
