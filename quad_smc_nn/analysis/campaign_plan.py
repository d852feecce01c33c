"""
How a campaign's flights are cut into chunks: batch-compatible worlds, sizes, order.

:func:`plan` cuts the flights into chunks each of one batch of the array core
(:func:`batch_key`), of near-equal sizes within :data:`MIN_CHUNK`-:data:`MAX_CHUNK`,
sorted by the parts of the plant they exercise (:func:`feature_key`);
:func:`batched_groups` says which groups are large enough to fly as arrays, and a
controller without the batched form never is (:func:`unbatched_line` says so).
"""

import collections
import math
from typing import Dict, List, Optional, Sequence, Tuple

from quad_smc_nn.core.controllers import CONTROLLERS
from quad_smc_nn.core.offline import shared_sim
from quad_smc_nn.core.scenario import Scenario

# Largest batch: the lean 40 s logs of 1,536 worlds are ~1.6 GB per process; the array
# core is fastest per world between about 1,000 and 2,000 worlds (numpy calls amortised,
# the state still in cache).
MAX_CHUNK = 1536
MIN_CHUNK = 64  # smaller batches pay numpy's per-call overhead more than they balance
CHUNKS_PER_WORKER = 1  # the largest batches; plan() makes the count a multiple of the workers


class CampaignError(ValueError):
    """Bad campaign input (a changed argument, a missing engine): one line for the user."""


def batch_key(scenario: Scenario) -> Tuple:
    """Return what worlds must share to fly in one batch (the array core's rule)."""
    return (shared_sim(scenario.sim), CONTROLLERS[scenario.controller.kind].cls.__name__)


def feature_key(scenario: Scenario) -> Tuple:
    """Return which optional parts of the plant a world exercises (sorts chunks)."""
    d = scenario.disturbance
    return (bool(d.wind_x or d.wind_y or d.wind_z), d.gust_std > 0.0, d.payload_mass > 0.0,
            bool(d.has_noise), scenario.sim.motor_time_constant > 0.0, scenario.controller.kind)


def chunk_size(flights: int, workers: int) -> int:
    """Return the default chunk size: a few chunks per worker, within the batch limits."""
    per = math.ceil(flights / max(1, workers * CHUNKS_PER_WORKER))
    return max(MIN_CHUNK, min(MAX_CHUNK, per))


def batched_groups(scenarios: Sequence[Scenario], min_batch: int) -> set:
    """Return the batch keys of the groups of at least ``min_batch`` worlds that batch."""
    sizes: Dict[Tuple, int] = {}
    for s in scenarios:
        if CONTROLLERS[s.controller.kind].cls.BATCHED:
            key = batch_key(s)
            sizes[key] = sizes.get(key, 0) + 1
    return {k for k, n in sizes.items() if n >= min_batch}


def unbatched_line(scenarios: Sequence[Scenario]) -> Optional[str]:
    """Return the line that says which controllers fly world by world (None: all batch)."""
    kinds = collections.Counter(s.controller.kind for s in scenarios
                                if not CONTROLLERS[s.controller.kind].cls.BATCHED)
    return ('campaign: no batched form, flown world by world: ' + ', '.join(
        f'{kind} ({n} flights)' for kind, n in sorted(kinds.items()))) if kinds else None


def plan(scenarios: Sequence[Scenario], indices: Sequence[int], size: int,
         workers: int = 1) -> List[List[int]]:
    """
    Return chunks of ``indices`` (into ``scenarios``) of at most ``size``, largest first.

    Each group of batch-compatible worlds is cut into near-equal pieces, so that no
    chunk is a small remainder; within a group the worlds are sorted by
    :func:`feature_key`, so that a chunk mostly exercises one part of the plant. With
    ``workers`` the chunk count is made a multiple of it where the groups allow (the
    group with the largest pieces is cut once more), so that no worker waits alone for
    a last chunk at the end.
    """
    if size < 1:
        raise CampaignError(f'the chunk size must be at least 1, got {size}')
    groups: Dict[Tuple, List[int]] = {}
    for i in indices:
        groups.setdefault(batch_key(scenarios[i]), []).append(i)
    members = list(groups.values())
    pieces = [math.ceil(len(m) / size) for m in members]
    while workers > 1 and sum(pieces) % workers and any(
            len(m) > p for m, p in zip(members, pieces)):
        largest = max(range(len(members)), key=lambda g: len(members[g]) / pieces[g])
        pieces[largest] += 1
    out = []
    for group, count in zip(members, pieces):
        group.sort(key=lambda i: (feature_key(scenarios[i]), i))
        bounds = [round(k * len(group) / count) for k in range(count + 1)]
        out += [group[a:b] for a, b in zip(bounds, bounds[1:])]
    return sorted(out, key=len, reverse=True)
