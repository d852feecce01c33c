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


def wrap_angle(a, ops=SCALAR):
    """Wrap an angle to [-pi, pi)."""
    if ops is SCALAR:
        return (a + math.pi) % (2.0 * math.pi) - math.pi
    return np.mod(a + np.pi, 2.0 * np.pi) - np.pi
