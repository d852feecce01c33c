"""
Elementwise math for one world (floats) or many worlds at once (numpy arrays).

The model and the controllers are written once against these namespaces: with
``SCALAR`` each state component is a float (fast for a single flight in plain
Python), with ``ARRAY`` it is an array holding one value per world (the batched
simulator). The same formulas therefore fly both, and a test can compare them.
"""

import math

import numpy as np


def _clip(x, lo, hi):
    return lo if x < lo else (hi if x > hi else x)


def _sign(x):
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def _where(condition, a, b):
    return a if condition else b


class ScalarOps:
    """Math on Python floats."""

    any_of = staticmethod(bool)

    @staticmethod
    def column(values):
        """Return the one world's value of a per-world sequence."""
        return values[0]

    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    tanh = staticmethod(math.tanh)
    asin = staticmethod(math.asin)
    sqrt = staticmethod(math.sqrt)
    exp = staticmethod(math.exp)
    clip = staticmethod(_clip)
    sign = staticmethod(_sign)
    where = staticmethod(_where)
    maximum = staticmethod(max)
    minimum = staticmethod(min)


class ArrayOps:
    """Math on numpy arrays, one element per world."""

    any_of = staticmethod(np.any)

    @staticmethod
    def column(values):
        """Return a per-world sequence as a float array."""
        return np.array(values, dtype=float)

    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    tanh = staticmethod(np.tanh)
    asin = staticmethod(np.arcsin)
    sqrt = staticmethod(np.sqrt)
    exp = staticmethod(np.exp)
    sign = staticmethod(np.sign)
    where = staticmethod(np.where)
    maximum = staticmethod(np.maximum)
    minimum = staticmethod(np.minimum)

    @staticmethod
    def clip(x, lo, hi):
        """Clip elementwise (minimum/maximum is faster than np.clip on small arrays)."""
        return np.minimum(np.maximum(x, lo), hi)


SCALAR = ScalarOps()
ARRAY = ArrayOps()


def is_batch(params) -> bool:
    """Return whether parameters are one per world (a sequence) rather than one set."""
    return isinstance(params, (list, tuple))


def ops_of(value):
    """Return the namespace of a value: ARRAY for numpy arrays, SCALAR for floats."""
    return ARRAY if isinstance(value, np.ndarray) else SCALAR


def wrap_angle(a):
    """Wrap an angle (float or array) to [-pi, pi); % has the divisor's sign for both."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi
