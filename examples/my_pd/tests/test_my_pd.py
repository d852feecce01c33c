"""My controller's tests: the contract kit, offline and through the real graph."""

from quad_smc_nn.testing import check_controller, check_graph_flight


def test_my_pd_keeps_the_contract():
    """Every check of the kit (docs/plugins.md), offline, a few seconds."""
    assert check_controller('my_pd')


def test_my_pd_flies_the_graph_as_offline():
    """A 3 s lockstep flight through the real graph equals the offline one."""
    assert check_graph_flight('my_pd') <= 1e-6
