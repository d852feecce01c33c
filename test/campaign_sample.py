"""A small robustness campaign's flights, for the campaign tests of both tiers."""

from quad_smc_nn.analysis import robustness as rb


def sample(seeds=1, kinds=('nominal', 'constant wind', 'gusts', 'sensor noise', 'motor lag')):
    """Return the flights of one trajectory, 11 s, of the conditions ``kinds``."""
    return [f for f in rb.matrix(seeds=seeds, duration=11.0, trajectories=('circle',))
            if f.condition.kind in kinds]
