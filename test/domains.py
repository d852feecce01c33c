"""
One domain ID per test graph: a counter plus a pid-based offset, within this run's range.

The range is 1-101, or ``QUAD_TEST_DOMAINS`` ('34-67'), so that suites run side by side
on one machine never share a domain. The run's own ROS_DOMAIN_ID is skipped.
"""

import itertools
import os

_domains = itertools.count()


def _domain_range():
    """Return the (first, last) domain IDs this run may use: QUAD_TEST_DOMAINS, else 1-101."""
    spec = os.environ.get('QUAD_TEST_DOMAINS', '')
    if not spec:
        return 1, 101
    first, _, last = spec.partition('-')
    first, last = int(first), int(last or first)
    if not 0 <= first <= last <= 101:
        raise ValueError(f'QUAD_TEST_DOMAINS={spec!r}: give a range a-b within 0-101')
    return first, last


def next_domain() -> int:
    """Return a domain ID for one test (never the run's own ROS_DOMAIN_ID)."""
    taken = os.environ.get('ROS_DOMAIN_ID', '')
    first, last = _domain_range()
    size = last - first + 1
    for _ in range(size + 1):
        domain = first + (os.getpid() * 7 + next(_domains)) % size
        if str(domain) != taken or size == 1:
            return domain
    raise AssertionError('unreachable')
