"""
An example trajectory plugin (``waypoints``): a minimum-snap path through fixed waypoints.

Registered in the entry-point group ``quad_smc_nn.trajectories``. The path is piecewise
polynomial of degree 7 in each of x, y, z and the yaw, through the waypoints at fixed
times: at rest (velocity, acceleration and jerk zero) at the first and the last one,
and continuous up to the sixth derivative at the others. That is the exact minimiser of
the integral of the squared snap with the waypoints and times fixed (Mellinger and Kumar,
"Minimum snap trajectory generation and control for quadrotors", ICRA 2011; with fixed
times the optimum's Euler-Lagrange condition is p^(8) = 0 on each piece and C^6 at the
knots), found once by one linear solve. Before the first time the reference holds the
first point (where the vehicle climbs from the ground), after the last time it holds the
last; velocity and acceleration are the exact derivatives everywhere.

This module imports only the trajectory base (``quad_smc_nn.core.trajectories``, ops):
the registry loads it while ``quad_smc_nn.core`` itself is loading.
"""

import bisect
import math

import numpy as np
from quad_smc_nn.core.ops import ops_of
from quad_smc_nn.core.trajectories import Reference, Trajectory

DEGREE = 7  # minimum snap: degree 2 * 4 - 1
REST_ORDERS = 3  # velocity, acceleration and jerk are zero at the first and last point
# The default path: a loop from (0, 0, 1) (a metre above the start point on the ground),
# climbing to 2.5 m and back, yawing up to 1.2 rad; one waypoint every 5 s from t = 3 s.
POINTS = ((0.0, 0.0, 1.0), (2.0, 0.0, 1.5), (2.0, 2.0, 2.0), (0.0, 2.5, 2.5),
          (-1.0, 1.0, 2.0), (0.0, 0.0, 1.0))
YAWS = (0.0, 0.4, 1.2, 0.8, 0.4, 0.0)
TIMES = (3.0, 8.0, 13.0, 18.0, 23.0, 28.0)


def _derivative_row(order: int, s: float, duration: float):
    """Return the coefficients' weights of the order-th time derivative at s in [0, 1]."""
    row = [0.0] * (DEGREE + 1)
    for k in range(order, DEGREE + 1):
        row[k] = math.factorial(k) / math.factorial(k - order) * s ** (k - order)
    return [v / duration ** order for v in row]


def minimum_snap(values, times) -> np.ndarray:
    """
    Return the minimum-snap pieces through ``values`` at ``times`` (one coordinate).

    The result has one row per piece: the coefficients c_k of p = sum c_k s^k in the
    piece's normalised time s = (t - t_i) / (t_{i+1} - t_i), k = 0..7.
    """
    pieces = len(values) - 1
    size = (DEGREE + 1) * pieces
    matrix, rhs = np.zeros((size, size)), np.zeros(size)
    durations = np.diff(times)
    row = 0

    def put(piece, order, s, value, sign=1.0):
        cols = slice(piece * (DEGREE + 1), (piece + 1) * (DEGREE + 1))
        matrix[row, cols] += sign * np.array(_derivative_row(order, s, durations[piece]))
        rhs[row] = value

    for order in range(REST_ORDERS + 1):  # the ends: the points, at rest
        put(0, order, 0.0, values[0] if order == 0 else 0.0)
        row += 1
        put(pieces - 1, order, 1.0, values[-1] if order == 0 else 0.0)
        row += 1
    for knot in range(1, pieces):  # inner points: passed through, C^6 across
        put(knot - 1, 0, 1.0, values[knot])
        row += 1
        put(knot, 0, 0.0, values[knot])
        row += 1
        for order in range(1, DEGREE):
            put(knot - 1, order, 1.0, 0.0)
            put(knot, order, 0.0, 0.0, sign=-1.0)
            row += 1
    return np.linalg.solve(matrix, rhs).reshape(pieces, DEGREE + 1)


class Waypoints(Trajectory):
    """A minimum-snap path through fixed 3D waypoints and yaws; holds the ends."""

    name = 'waypoints'
    doc = ('minimum-snap path through 6 waypoints from (0, 0, 1), a loop to 2.5 m over '
           't = 3-28 s, yaw up to 1.2 rad; holds the last point (plugin quad-lee-se3)')

    def __init__(self, points=POINTS, yaws=YAWS, times=TIMES):
        """Solve the path through ``points`` (x, y, z) and ``yaws`` (rad) at ``times`` (s)."""
        if not len(points) == len(yaws) == len(times) >= 2:
            raise ValueError('waypoints: one yaw and one time per point, at least two points')
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError('waypoints: the times must increase')
        self.times = tuple(float(t) for t in times)
        self.start, self.end = self.times[0], self.times[-1]
        coords = list(zip(*points)) + [tuple(yaws)]  # x, y, z, yaw
        durations = np.diff(self.times)
        # Per coordinate and derivative order 0..2: the pieces' coefficients in s, scaled
        # to time derivatives (d/dt = d/ds / T), as arrays (batches) and lists (floats).
        self._arrays = []
        for values in coords:
            c = minimum_snap(values, self.times)
            orders = []
            for order in range(3):
                k = np.arange(order, DEGREE + 1)
                weights = np.array([math.factorial(i) / math.factorial(i - order) for i in k])
                orders.append(c[:, order:] * weights / durations[:, None] ** order)
            self._arrays.append(orders)
        self._lists = [[a.tolist() for a in orders] for orders in self._arrays]
        self._durations, self._duration_list = durations, durations.tolist()
        self._inner = list(self.times[1:-1])

    def sample(self, t):
        """Return the reference at time t (s): a float, or an array of times."""
        ops = ops_of(t)
        u = ops.clip(t, self.start, self.end)
        # 1 inside (start, end), 0 outside: the derivatives of a held point are zero.
        moving = ops.where(t > self.start, 1.0, 0.0) * ops.where(t < self.end, 1.0, 0.0)
        if isinstance(t, np.ndarray):
            piece = np.searchsorted(self._inner, u, side='right')
            s = (u - np.asarray(self.times)[piece]) / self._durations[piece]
            values = [[_horner(orders[r][piece], s) for r in range(3)]
                      for orders in self._arrays]
        else:
            piece = bisect.bisect_right(self._inner, u)
            s = (u - self.times[piece]) / self._duration_list[piece]
            values = [[_horner(orders[r][piece], s) for r in range(3)]
                      for orders in self._lists]
        (x, y, z, yaw) = values
        return Reference((x[0], y[0], z[0]),
                         (x[1] * moving, y[1] * moving, z[1] * moving),
                         (x[2] * moving, y[2] * moving, z[2] * moving),
                         yaw[0], yaw[1] * moving, yaw[2] * moving)


def _horner(coefficients, s):
    """Return sum c_k s^k for coefficients c_0.. (a list, or an array with k last)."""
    if isinstance(coefficients, np.ndarray):
        value = coefficients[..., -1]
        for k in range(coefficients.shape[-1] - 2, -1, -1):
            value = value * s + coefficients[..., k]
        return value
    value = coefficients[-1]
    for c in coefficients[-2::-1]:
        value = value * s + c
    return value
