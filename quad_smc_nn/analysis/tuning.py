"""
Gains tuned over the robustness campaign's cells, judged on seeds the tuning never saw.

A controller's own parameter group (``smc``, ``pid``, ``ismc``, a plugin's) is
searched by Optuna: each trial flies the cells (trajectories x disturbance
conditions x training seeds, :func:`quad_smc_nn.analysis.robustness.matrix`) on the
batched core and is scored by :func:`score`; the best trial and the scenario's own
(hand-set, Table 2 by default) values are then flown on the hold-out seeds and
compared per cell. The search space comes from each field's ``spec()``; this module is
the pure part (spaces, scores, comparisons, the tuned file) and
:mod:`quad_smc_nn.analysis.tuning_study` the study in its storage.
"""

from dataclasses import fields
import math
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

import numpy as np
from quad_smc_nn.analysis import robustness
from quad_smc_nn.analysis.flight_metrics import SUCCESS_BOUND
from quad_smc_nn.core.controllers import CONTROLLERS
from quad_smc_nn.core.params import check_value, ParameterError, short
from quad_smc_nn.core.scenario import Scenario
import yaml

SPAN = 4.0  # a tuned field searches [default / SPAN, default * SPAN] (log) within its range
# The objective: failed flights first, then these, each mapped to [0, 1) by x / (x + scale)
# and weighted so that the sum stays below one failure.
WEIGHTS = (('rmse_3d', 0.5, 0.1), ('osc_u1', 0.3, 1.0), ('tv_u1', 0.2, 10.0))
MARGIN = 1.05  # tuned is as good as hand-set in a cell: success not lower, RMSE at most 5 % up
# mean: the weighted terms over all flights; cells: first no cell worse than the hand-set's
OBJECTIVES = ('mean', 'cells')
# The command line's names of the disturbance kinds (robustness.KINDS).
KIND_NAMES = {'nominal': 'nominal', 'paper': 'paper A..D', 'wind': 'constant wind',
              'gusts': 'gusts', 'payload': 'payload step', 'mass': 'mass mismatch',
              'inertia': 'inertia mismatch', 'lag': 'motor lag', 'noise': 'sensor noise'}


class Dim(NamedTuple):
    """One searched field: its range and whether it is searched on a log scale."""

    name: str
    low: float
    high: float
    log: bool


class Space:
    """The fields of one group that a study searches, and the values it holds fixed."""

    def __init__(self, group: type, dims: Sequence[Dim], fixed: Mapping[str, Any]):
        self.group, self.dims, self.fixed = group, tuple(dims), dict(fixed)

    @classmethod
    def of(cls, group: type, tune: Optional[Sequence[str]] = None,
           ranges: Optional[Mapping[str, Tuple[float, float]]] = None,
           frozen: Optional[Mapping[str, Any]] = None, span: float = SPAN,
           base: Any = None) -> 'Space':
        """
        Return the space of ``group`` (a ParamGroup class); ParameterError if bad.

        ``tune``: the fields searched (default every number whose value is not 0);
        ``ranges``: a field's range (within its spec's), searched even if its value is
        0; ``frozen``: fields held (at a value, or None: the base's); ``base``: the
        group's values a range is built around (default: its defaults).
        """
        if not span > 1.0:
            raise ParameterError(f'the search span must be above 1, got {short(span)}')
        base = base or group()
        meta = {f.name: f for f in fields(group)}
        numbers = [n for n, f in meta.items() if isinstance(f.default, (int, float))
                   and not isinstance(f.default, bool)]
        ranges, frozen = dict(ranges or {}), dict(frozen or {})
        for name in [*(tune or ()), *ranges, *frozen]:
            if name not in meta:
                raise ParameterError(f'{group.GROUP}.{name}: not a parameter of the group '
                                     f'(known: {", ".join(sorted(meta))})')
        fixed = {}
        for name, value in frozen.items():
            fixed[name] = getattr(base, name) if value is None else check_value(
                group.GROUP, name, meta[name].metadata, meta[name].default, value)
        chosen = list(tune) if tune else [n for n in numbers if getattr(base, n) != 0]
        chosen += [n for n in ranges if n not in chosen]
        dims = []
        for name in chosen:
            if name in fixed:
                continue
            if name not in numbers:
                raise ParameterError(f'{group.GROUP}.{name}: only numbers are searched '
                                     f'(hold it with --set)')
            m, value = meta[name].metadata, float(getattr(base, name))
            lo = m['min'] if m['min'] is not None else -math.inf
            hi = m['max'] if m['max'] is not None else math.inf
            if name in ranges:
                low, high = ranges[name]
                where = f'{group.GROUP}.{name}: the range {low:g}:{high:g}'
                if not low < high:
                    raise ParameterError(f'{where} is empty (the low end must be below the high)')
                if low < lo or high > hi:
                    raise ParameterError(f"{where} is outside the parameter's range "
                                         f'[{lo:g}, {hi:g}]')
            elif value == 0:
                raise ParameterError(f'{group.GROUP}.{name} is 0: give its range to search it')
            else:
                low, high = max(lo, value / span), min(hi, value * span)
            dims.append(Dim(name, float(low), float(high), low > 0))
        if not dims:
            raise ParameterError(f'{group.GROUP}: nothing left to search')
        return cls(group, dims, fixed)

    def suggest(self, trial) -> Dict[str, Any]:
        """Return the group's values a trial asks (Optuna's suggest_float per field)."""
        values = {d.name: trial.suggest_float(d.name, d.low, d.high, log=d.log)
                  for d in self.dims}
        return {**values, **self.fixed}

    def distributions(self) -> Dict[str, Any]:
        """Return Optuna's distribution of every searched field."""
        from optuna.distributions import FloatDistribution
        return {d.name: FloatDistribution(d.low, d.high, log=d.log) for d in self.dims}

    def holds(self, values: Mapping[str, Any]) -> bool:
        """Whether ``values`` of the searched fields all lie in the space."""
        return all(d.low <= float(values[d.name]) <= d.high for d in self.dims)

    def definition(self) -> Dict[str, Any]:
        """Return what defines the space (a study refuses another one)."""
        return {'group': self.group.GROUP,
                'dims': [[d.name, d.low, d.high, d.log] for d in self.dims],
                'fixed': {k: self.fixed[k] for k in sorted(self.fixed)}}


def parse_range(text: str) -> Tuple[str, float, float]:
    """Return (field, low, high) of ``FIELD=LOW:HIGH``; ParameterError if malformed."""
    name, sep, span = text.partition('=')
    low, colon, high = span.partition(':')
    try:
        if not (sep and colon):
            raise ValueError
        return field_name(name), float(low), float(high)
    except ValueError:
        raise ParameterError(f'--range {short(text)}: expected FIELD=LOW:HIGH, e.g. '
                             'smc.k1=2:40') from None


def parse_freeze(text: str) -> Tuple[str, Any]:
    """Return (field, value or None) of ``FIELD`` or ``FIELD=VALUE`` (the value as YAML)."""
    name, sep, value = text.partition('=')
    if not sep:
        return field_name(name), None
    try:
        return field_name(name), yaml.safe_load(value)
    except yaml.YAMLError:
        raise ParameterError(f'--freeze {short(text)}: the value is not YAML') from None


def field_name(name: str) -> str:
    """Return the field of ``group.field`` or ``field`` (the group is checked by the caller)."""
    return name.rpartition('.')[2]


def check_group_names(group: type, names: Sequence[str]) -> None:
    """Raise ParameterError if a ``group.field`` name names another group than ``group``."""
    for name in names:
        prefix = name.rpartition('.')[0]
        if prefix and prefix != group.GROUP:
            raise ParameterError(f'{name}: the tuned group is {group.GROUP}, not {prefix}')


class Score(NamedTuple):
    """What one trial's flights come to."""

    value: float  # the objective (lower is better)
    success_rate: float
    flights: int
    rmse_3d: Optional[float]  # medians over the finite flights
    osc_u1: Optional[float]
    tv_u1: Optional[float]
    cell_penalty: Optional[float] = None  # objective 'cells': the sum of cell_penalty's


def score(results: Sequence[Mapping[str, Any]], cells: Optional[Mapping[str, Any]] = None,
          hand: Optional[Mapping[str, Any]] = None) -> Score:
    """
    Return the objective of a trial's flights (lower is better).

    value = failed flights + sum over (metric, weight, scale) of WEIGHTS of
    weight * mean(x / (x + scale)), where a diverged flight's x counts as infinite:
    one more success always wins over any gain in tracking RMSE, then U1 oscillation
    time, then control effort (U1's total variation).

    With ``cells`` and ``hand`` (``cell_summary`` of this trial and of the hand-set
    values: objective 'cells') the fraction after the failures is instead
    (cell_penalty + those terms) / (cells + 1): one more success still always wins;
    then fewer cells worse than the hand-set, then the terms.
    """
    if not results:
        raise ValueError('a score needs at least one flight')
    failures = sum(not r['success'] for r in results)
    terms = 0.0
    medians = {}
    for key, weight, scale in WEIGHTS:
        x = np.array([r[key] if r.get('finite', True) else math.inf for r in results], float)
        x = np.where(np.isnan(x), math.inf, x)
        finite = x[np.isfinite(x)]
        terms += weight * float((np.sum(finite / (finite + scale)) + len(x) - len(finite))
                                / len(x))  # an infinite x counts as 1
        medians[key] = float(np.median(finite)) if len(finite) else None
    penalty = None
    if hand is not None:
        penalty = cell_penalty(cells or {}, hand)
        terms = (penalty + terms) / (len(hand) + 1)
    return Score(failures + terms, 1.0 - failures / len(results), len(results), **medians,
                 cell_penalty=penalty)


def cell_of(flight: robustness.Flight) -> str:
    """Return the name of a flight's cell: 'trajectory kind magnitude'."""
    return f'{flight.trajectory} {flight.condition.kind} {flight.condition.magnitude:g}'


def cell_summary(runs: Sequence[robustness.Flight],
                 results: Sequence[Mapping[str, Any]]) -> Dict[str, Dict[str, Any]]:
    """Return per cell the success rate and the median finite RMSE (None if none), JSON-plain."""
    cells: Dict[str, List[Mapping[str, Any]]] = {}
    for f, r in zip(runs, results):
        cells.setdefault(cell_of(f), []).append(r)
    out = {}
    for name, rs in cells.items():
        rmse = [r['rmse_3d'] for r in rs if r.get('finite', True) and math.isfinite(r['rmse_3d'])]
        out[name] = {'success_rate': sum(bool(r['success']) for r in rs) / len(rs),
                     'rmse_3d': float(np.median(rmse)) if rmse else None}
    return out


def cell_penalty(cells: Mapping[str, Mapping[str, Any]],
                 hand: Mapping[str, Mapping[str, Any]]) -> float:
    """
    Return the sum over the hand-set's cells of how much worse this trial is, each in [0, 1].

    A cell's penalty is 1 when its success rate is lower than the hand-set's there, or
    when it has no finite RMSE where the hand-set has one; else it grows linearly from 0
    at the hand-set's median RMSE to 1 at MARGIN times it (where ``compare`` says "not as
    good"). A cell the hand-set never flew to a finite RMSE costs nothing but its failures.
    """
    total = 0.0
    for name, h in hand.items():
        mine = cells.get(name)
        if mine is None or mine['success_rate'] < h['success_rate']:
            total += 1.0
        elif h['rmse_3d'] is not None:
            if mine['rmse_3d'] is None:
                total += 1.0
            else:
                total += min(1.0, max(0.0, (mine['rmse_3d'] / h['rmse_3d'] - 1.0)
                                      / (MARGIN - 1.0)))
    return total


def flights(base: Scenario, kind: str, seeds: Sequence[int], trajectories: Sequence[str],
            kinds: Sequence[str]) -> List[robustness.Flight]:
    """Return controller ``kind``'s flights of the cells on ``seeds`` (base's own gains)."""
    return robustness.matrix(seeds=seeds, base=base.with_(controller={'kind': kind}),
                             controllers=[CONTROLLERS[kind].label],
                             trajectories=trajectories, kinds=kinds)


def split_seeds(train: int, holdout: int) -> Tuple[List[int], List[int]]:
    """Return the training seeds (0 .. train-1) and the hold-out seeds after them."""
    if train < 1 or holdout < 1:
        raise ParameterError(f'the training and hold-out seeds must be at least 1 each, got '
                             f'{train} and {holdout}')
    return list(range(train)), list(range(train, train + holdout))


def compare(hand: Sequence[robustness.Flight], hand_results: Sequence[Mapping],
            tuned_results: Sequence[Mapping]) -> List[Dict[str, Any]]:
    """
    Return one row per cell (trajectory, condition): hand-set against tuned.

    ``hand`` are the hand-set flights; the tuned flights are the same cells and seeds in
    the same order. A row is ``better_or_equal`` when the tuned success rate is not lower
    and its median RMSE at most MARGIN times the hand-set one.
    """
    sides = {'hand': cell_summary(hand, hand_results), 'tuned': cell_summary(hand, tuned_results)}
    cells: Dict[str, Dict[str, Any]] = {}
    for f in hand:
        cell = cells.setdefault(cell_of(f), {
            'trajectory': f.trajectory, 'kind': f.condition.kind,
            'magnitude': f.condition.magnitude, 'unit': f.condition.unit, 'flights': 0})
        cell['flights'] += 1
    rows = []
    for name, cell in cells.items():
        for who, summary in sides.items():
            rmse = summary[name]['rmse_3d']
            cell[who] = {'success_rate': summary[name]['success_rate'],
                         'rmse_3d': math.inf if rmse is None else rmse}
        h, t = cell['hand'], cell['tuned']
        cell['better_or_equal'] = bool(t['success_rate'] >= h['success_rate'] and (
            t['rmse_3d'] <= MARGIN * h['rmse_3d'] or not math.isfinite(h['rmse_3d'])))
        rows.append(cell)
    return rows


def compare_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """Return the per-cell comparison as a Markdown table and a closing count."""
    out = ['| trajectory | condition | flights | success hand-set | success tuned | '
           'RMSE hand-set [m] | RMSE tuned [m] | tuned as good |', '|---' * 8 + '|']
    for r in rows:
        out.append(f'| {r["trajectory"]} | {r["kind"]} {r["magnitude"]:g} {r["unit"]} | '
                   f'{r["flights"]} | {100 * r["hand"]["success_rate"]:.0f} % | '
                   f'{100 * r["tuned"]["success_rate"]:.0f} % | {r["hand"]["rmse_3d"]:.3g} | '
                   f'{r["tuned"]["rmse_3d"]:.3g} | {"yes" if r["better_or_equal"] else "no"} |')
    good = sum(r['better_or_equal'] for r in rows)
    out += ['', f'Tuned is as good as hand-set (success not lower, median RMSE at most '
            f'{100 * (MARGIN - 1):.0f} % higher; success: 3D error below {SUCCESS_BOUND:g} m '
            f'after the transient) in {good} of {len(rows)} cells.']
    return '\n'.join(out) + '\n'


def tuned_file(kind: str, values: Mapping[str, Any], provenance: Sequence[str]) -> str:
    """
    Return the tuned gains as a ROS 2 parameters file that is also a scenario file.

    ``/**: ros__parameters:`` holds ``controller.kind`` and the group's values, so the
    nodes read it with ``--ros-args --params-file`` and every command with
    ``--scenario`` (:func:`quad_smc_nn.scenario_file.read_sections` unwraps it);
    ``provenance`` lines head it as comments.
    """
    group = CONTROLLERS[kind].group
    body = {'/**': {'ros__parameters': {'controller': {'kind': kind},
                                        group.GROUP: dict(values)}}}
    head = ''.join(f'# {line}\n' for line in provenance)
    return head + yaml.safe_dump(body, sort_keys=False, default_flow_style=False)
