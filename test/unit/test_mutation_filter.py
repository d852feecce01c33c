"""
The desired-angle command filter against its closed-form solution, and the matrix exponential.

Written for the mutation run (docs/mutation.md) but ordinary fast tests. SPEC 6's
filter c'' = wn^2 (d - c) - 2 zeta wn c' with d held over a sample (docs/model.md:
exact zero-order hold) has, for e = c - d, the textbook solutions of
e'' + 2 zeta wn e' + wn^2 e = 0 written out below for the under-, critically and
over-damped cases, from any (c, c'), never through the code's matrices.
"""

import math

import numpy as np
import pytest
from quad_smc_nn.core.controllers import _expm, CommandFilter


def exact_hold(c, v, d, omega, zeta, t):
    """Return (c, c') after t seconds with the input d held, from (c, c') = (c, v)."""
    e0, a = c - d, zeta * omega
    if zeta < 1.0:
        wd = omega * math.sqrt(1.0 - zeta * zeta)
        decay, cos, sin = math.exp(-a * t), math.cos(wd * t), math.sin(wd * t)
        e = decay * (e0 * cos + (v + a * e0) / wd * sin)
        rate = decay * (v * cos - (a * v + omega * omega * e0) / wd * sin)
    elif zeta == 1.0:
        k = v + omega * e0
        decay = math.exp(-omega * t)
        e, rate = (e0 + k * t) * decay, (v - omega * k * t) * decay
    else:
        b = omega * math.sqrt(zeta * zeta - 1.0)
        r1, r2 = -a + b, -a - b
        big = (v - r2 * e0) / (r1 - r2)
        small = e0 - big
        e = big * math.exp(r1 * t) + small * math.exp(r2 * t)
        rate = r1 * big * math.exp(r1 * t) + r2 * small * math.exp(r2 * t)
    return d + e, rate


CASES = [(20.0, 1.0, 0.004), (20.0, 0.3, 0.004), (35.0, 2.5, 0.004), (1000.0, 0.7, 0.01),
         (600.0, 1.0, 0.02), (800.0, 3.0, 0.01), (3.0, 0.5, 0.1)]
TARGETS = (0.3, 0.3, -0.2, 0.5, 0.5, 0.5, -0.1, 0.0, 0.0)


@pytest.mark.parametrize('omega, zeta, period', CASES)
def test_filter_follows_the_exact_solution_sample_by_sample(omega, zeta, period):
    f = CommandFilter(omega, zeta, period, 0.0)
    c, v = 0.0, 0.0
    scale = max(1.0, omega)  # rates reach about omega times the step
    for d in TARGETS:
        value, rate, acc = f.output(d)
        assert value == pytest.approx(c, rel=1e-11, abs=1e-13)
        assert rate == pytest.approx(v, rel=1e-10, abs=1e-12 * scale)
        want_acc = omega * omega * (d - c) - 2.0 * zeta * omega * v
        assert acc == pytest.approx(want_acc, rel=1e-9, abs=1e-12 * scale * scale)
        f.advance(d)
        c, v = exact_hold(c, v, d, omega, zeta, period)


def test_filter_output_does_not_move_it_and_advance_does():
    f = CommandFilter(20.0, 1.0, 0.004, 0.0)
    f.advance(1.0)
    before = (f.value, f.rate)
    assert f.output(0.7)[:2] == before
    assert f.output(0.7) == f.output(0.7)
    f.advance(0.7)
    assert (f.value, f.rate) != before


def test_a_batched_filter_equals_scalar_ones():
    omega, zeta, period = 35.0, 0.6, 0.004
    batch = CommandFilter(omega, zeta, period, np.zeros(3))
    singles = [CommandFilter(omega, zeta, period, 0.0) for _ in range(3)]
    for k in range(5):
        targets = np.array([0.1 * k, -0.2, 0.05 * k * k])
        out = batch.output(targets)
        for i, single in enumerate(singles):
            assert [o[i] for o in out] == pytest.approx(single.output(targets[i]), rel=1e-12,
                                                        abs=1e-15)
            single.advance(targets[i])
        batch.advance(targets)


# --- The matrix exponential ----------------------------------------------------------------

def test_expm_of_zero_is_the_identity():
    assert np.array_equal(_expm(np.zeros((3, 3))), np.eye(3))


def test_expm_of_a_diagonal_is_the_exponential_of_each_entry():
    values = (-3.0, 0.2, 12.0)
    got = _expm(np.diag(values))
    assert np.allclose(np.diag(got), np.exp(values), rtol=1e-12, atol=0.0)
    assert np.count_nonzero(got - np.diag(np.diag(got))) == 0


def test_expm_of_a_nilpotent_matrix_is_its_finite_series():
    n = np.array([[0.0, 5.0, 0.0], [0.0, 0.0, 5.0], [0.0, 0.0, 0.0]])
    want = np.eye(3) + n + n @ n / 2.0
    assert np.allclose(_expm(n), want, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize('angle', [0.3, 7.0, 250.0])
def test_expm_of_a_skew_matrix_is_a_rotation(angle):
    """exp([[0, -a], [a, 0]]) rotates by a; a large a needs the scaling and squaring."""
    got = _expm(np.array([[0.0, -angle], [angle, 0.0]]))
    c, s = math.cos(angle), math.sin(angle)
    assert np.allclose(got, [[c, -s], [s, c]], rtol=0.0, atol=1e-12)
