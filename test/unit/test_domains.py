"""The tests' domain allocator keeps to QUAD_TEST_DOMAINS and skips the run's own domain."""

import domains
import pytest


def test_domains_stay_in_the_range_and_skip_the_runs_own(monkeypatch):
    monkeypatch.setenv('QUAD_TEST_DOMAINS', '34-36')
    monkeypatch.setenv('ROS_DOMAIN_ID', '35')
    seen = {domains.next_domain() for _ in range(30)}
    assert seen == {34, 36}


def test_without_a_range_every_domain_is_a_valid_one(monkeypatch):
    monkeypatch.delenv('QUAD_TEST_DOMAINS', raising=False)
    monkeypatch.setenv('ROS_DOMAIN_ID', '7')
    seen = {domains.next_domain() for _ in range(202)}
    assert seen == set(range(1, 102)) - {7}


@pytest.mark.parametrize('spec', ['50-40', '90-120', 'x'])
def test_a_bad_range_is_refused(monkeypatch, spec):
    monkeypatch.setenv('QUAD_TEST_DOMAINS', spec)
    with pytest.raises(ValueError):
        domains.next_domain()
