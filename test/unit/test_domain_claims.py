"""The parallel study's domains and CPUs, without a graph."""


from bringup_scripts.parallel import claim_domains, cpu_shares
from bringup_scripts.remote import DomainClaim
import pytest


def test_the_extra_domains_are_claimed_apart_from_the_first(monkeypatch, tmp_path):
    monkeypatch.setenv('QUAD_TEST_DOMAINS', '40-43')
    monkeypatch.setenv('ROS_DOMAIN_ID', '41')
    domains, claims = claim_domains(42, 3)
    try:
        assert domains[0] == 42 and len(set(domains)) == 3
        assert set(domains[1:]) <= {40, 43}  # neither the first nor this process's own
        with pytest.raises(Exception, match='taken'):
            claim_domains(42, 2)  # 40 and 43 are held: nothing is left in the range
    finally:
        for claim in claims:
            claim.release()
    again, claims = claim_domains(42, 3)  # released: free again
    for claim in claims:
        claim.release()
    assert sorted(again[1:]) == [40, 43]


def test_the_first_domain_is_locked_so_that_other_claimers_pass_it_by(monkeypatch):
    monkeypatch.setenv('QUAD_TEST_DOMAINS', '50-51')
    monkeypatch.setenv('ROS_DOMAIN_ID', '50')  # the study's own domain, flown in
    domains, claims = claim_domains(50, 1)
    try:
        assert domains == [50]
        # A Ray task (or another study) on this machine claims a domain: never 50.
        other = DomainClaim(50, 51, skip_own=False)
        assert other.domain == 51
        other.release()
    finally:
        for claim in claims:
            claim.release()


@pytest.mark.parametrize('cpus, jobs, shares', [
    ([0, 1], 2, [[0], [1]]),
    ([3, 1, 2, 0], 2, [[0, 1], [2, 3]]),  # sorted, contiguous halves
    (list(range(5)), 2, [[0, 1], [2, 3]]),  # equal shares; the odd one is left over
    ([0, 1], 3, [None, None, None]),  # more graphs than CPUs: none is pinned
    ([0, 1, 2], 1, [None]),  # one graph: the whole machine
])
def test_each_lockstep_graph_gets_cpus_of_its_own(cpus, jobs, shares):
    assert cpu_shares(cpus, jobs) == shares
