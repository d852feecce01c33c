"""
quad_tune's objective 'cells': each cell against the hand-set values, then the mean terms.

Pure: the penalty of a cell, the score's order (hypothesis), and a study in SQLite whose
flights are a function of the gains with a trade between two cells, where 'mean' buys
one cell with the other and 'cells' does not.
"""

import math

from hypothesis import given, settings, strategies as st
import pytest
from quad_smc_nn.analysis import robustness, tuning, tuning_study
from quad_smc_nn.core.controllers import SmcParams
from quad_smc_nn.core.scenario import Scenario


def _run(success=True, rmse=0.1, finite=True):
    return {'success': success, 'finite': finite, 'rmse_3d': rmse, 'osc_u1': 0.0, 'tv_u1': 1.0}


def _flight(trajectory='circle', magnitude=4.0):
    return robustness.Flight('SMC-NN', trajectory,
                             robustness.Condition('constant wind', magnitude, 'N'), 0, None)


@pytest.mark.parametrize('hand, mine, penalty', [
    ((1.0, 0.10), (1.0, 0.09), 0.0),    # better: nothing
    ((1.0, 0.10), (1.0, 0.10), 0.0),    # equal: nothing
    ((1.0, 0.10), (1.0, 0.1025), 0.5),  # half the margin up
    ((1.0, 0.10), (1.0, 0.105), 1.0),   # the margin: full
    ((1.0, 0.10), (1.0, 0.30), 1.0),    # beyond it: capped
    ((1.0, 0.10), (0.5, 0.01), 1.0),    # a lower success rate, however precise
    ((1.0, 0.10), (1.0, None), 1.0),    # no finite RMSE where the hand-set had one
    ((0.0, None), (0.0, None), 0.0),    # the hand-set never flew it either
    ((0.0, None), (1.0, 3.0), 0.0),
])
def test_a_cells_penalty_grows_from_the_hand_set_rmse_to_the_margin(hand, mine, penalty):
    cell = {'success_rate': hand[0], 'rmse_3d': hand[1]}
    own = {'success_rate': mine[0], 'rmse_3d': mine[1]}
    assert tuning.cell_penalty({'c': own}, {'c': cell}) == pytest.approx(penalty)
    assert tuning.cell_penalty({}, {'c': cell}) == 1.0  # a cell not flown: as bad as can be


def test_a_penalty_below_one_is_a_cell_the_comparison_calls_as_good():
    for rmse in (0.09, 0.1, 0.103, 0.1049, 0.106, 0.2):
        flights = [_flight(), _flight()]
        hand, mine = [_run(rmse=0.1)] * 2, [_run(rmse=rmse)] * 2
        rows = tuning.compare(flights, hand, mine)
        penalty = tuning.cell_penalty(tuning.cell_summary(flights, mine),
                                      tuning.cell_summary(flights, hand))
        assert (penalty < 1.0) == rows[0]['better_or_equal'], rmse


def test_the_cell_summary_names_each_cell_and_takes_the_median_finite_rmse():
    flights = [_flight('circle'), _flight('circle'), _flight('circle'), _flight('spiral', 2.0)]
    results = [_run(rmse=0.1), _run(rmse=0.3), _run(False, math.inf, finite=False),
               _run(False, math.inf, finite=False)]
    cells = tuning.cell_summary(flights, results)
    assert cells == {'circle constant wind 4': {'success_rate': 2 / 3, 'rmse_3d': 0.2},
                     'spiral constant wind 2': {'success_rate': 0.0, 'rmse_3d': None}}


outcome = st.tuples(st.booleans(), st.floats(1e-4, 10.0))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(outcome, outcome, outcome), min_size=1, max_size=6))
def test_one_more_success_still_outranks_any_cell_penalty(cells):
    flights = [_flight(magnitude=float(i)) for i in range(len(cells))]
    hand = [_run(*c[0]) for c in cells]
    hand_cells = tuning.cell_summary(flights, hand)
    scores = []
    for pick in (1, 2):
        results = [_run(*c[pick]) for c in cells]
        fails = sum(not r['success'] for r in results)
        s = tuning.score(results, tuning.cell_summary(flights, results), hand_cells)
        assert fails <= s.value < fails + 1
        assert 0.0 <= s.cell_penalty <= len(cells)
        scores.append((fails, s.value))
    (fa, va), (fb, vb) = scores
    if fa < fb:
        assert va < vb
    own = tuning.score(hand, hand_cells, hand_cells)
    assert own.cell_penalty == 0.0  # the hand-set against itself


def two_cells(scenarios):
    """Return metrics best at k4 = 4 on the circle, at the hand-set 2 on the spiral (a trade)."""
    out = []
    for s in scenarios:
        k4 = s.tuning.k4
        rmse = (abs(k4 - 4.0) + 0.01 if s.trajectory.kind == 'circle'
                else 0.05 + 0.02 * abs(k4 - 2.0))
        out.append({'success': True, 'finite': True, 'rmse_3d': rmse, 'osc_u1': 0.0,
                    'tv_u1': 1.0})
    return out


def _study(tmp_path, mode, flown):
    base = Scenario().with_(sim={'duration': 12.0})
    space = tuning.Space.of(SmcParams, tune=['k4'])
    cells = (['circle', 'spiral'], ['nominal'])
    defined = tuning_study.definition('smc_nn', space, base, [0], *cells, mode)
    study = tuning_study.open_study(f'sqlite:///{tmp_path / "study.db"}', mode, defined, 0)
    value = tuning_study.objective(space, base, 'smc_nn', [0], *cells, flown, mode)
    tuning_study.run(study, space, base.tuning.as_dict(), 16, value)
    return study, space, base


def test_cells_keeps_every_cell_where_the_mean_buys_one_with_the_other(tmp_path):
    best = {}
    for mode in tuning.OBJECTIVES:
        folder = tmp_path / mode
        folder.mkdir()
        study, space, base = _study(folder, mode, two_cells)
        best[mode] = tuning_study.best(study, space)['k4']
    spiral = {k: 0.05 + 0.02 * abs(k4 - 2.0) for k, k4 in best.items()}
    assert spiral['mean'] > tuning.MARGIN * 0.05  # mean: the spiral given up for the circle
    assert spiral['cells'] <= tuning.MARGIN * 0.05  # cells: no cell worse than hand-set
    assert abs(best['cells'] - 4.0) <= 2.0  # and the circle no worse than hand-set's 2.01


def test_the_hand_set_cells_are_kept_with_the_study_and_flown_once(tmp_path):
    calls = []

    def counted(scenarios):
        calls.append(len(scenarios))
        return two_cells(scenarios)

    study, space, base = _study(tmp_path, 'cells', counted)
    hand = [t for t in study.trials if t.user_attrs.get('hand_set')]
    assert len(hand) == 1 and study.user_attrs['hand_set_cells'] == hand[0].user_attrs['cells']
    assert hand[0].user_attrs['score']['cell_penalty'] == 0.0
    assert len(calls) == 16  # one batch a trial: the hand-set's cells not flown again
    with pytest.raises(tuning_study.TuneError, match='another objective'):
        tuning_study.open_study(f'sqlite:///{tmp_path / "study.db"}', 'cells',
                                tuning_study.definition(
                                    'smc_nn', space, base, [0], ['circle', 'spiral'],
                                    ['nominal'], 'mean'), 0)
