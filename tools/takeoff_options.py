"""
Print (JSON) what the take-off options change: demanded U1, rotor clip time, actual tilt.

    .venv/bin/python tools/takeoff_options.py [--duration 30]

Flies SMC-NN and ISMC-A on the circle, spiral and lemniscate (A..D = 0) with the
offline core: from the ground (the paper), with ``sim.start=on_path``, with
``trajectory.takeoff_blend=5`` and with ``controller.mixer=attitude_priority``, and
prints per flight the peak demanded U1 [N], the time with a rotor clipped [s], the
largest actual tilt arccos(cos phi cos theta) [deg] against the 35 deg command limit
and the 3D RMSE after 10 s [m]. docs/studies.md quotes its output.
"""

import argparse
import json

import numpy as np
from quad_smc_nn.analysis import beyond
from quad_smc_nn.core.offline import fly
from quad_smc_nn.core.scenario import Scenario

OPTIONS = {'ground (paper)': {}, 'sim.start=on_path': {'sim': {'start': 'on_path'}},
           'trajectory.takeoff_blend=5': {'trajectory': {'takeoff_blend': 5.0}},
           'controller.mixer=attitude_priority': {'controller': {'mixer': 'attitude_priority'}}}


def main():
    """Fly every option; print one JSON row per flight."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[1])
    parser.add_argument('--duration', type=float, default=30.0)
    args = parser.parse_args()
    rows = []
    for controller in ('smc_nn', 'ismc_adaptive'):
        for option, sections in OPTIONS.items():
            for trajectory in ('circle', 'spiral', 'lemniscate'):
                scenario = Scenario().with_(
                    sim={'duration': args.duration, **sections.get('sim', {})},
                    trajectory={'kind': trajectory, **sections.get('trajectory', {})},
                    controller={'kind': controller, **sections.get('controller', {})})
                log = fly(scenario)
                top = scenario.vehicle.rotor_speed_max
                late = log['t'] >= 10.0
                error = np.linalg.norm(log['position'] - log['position_ref'], axis=1)
                rows.append({
                    'controller': controller, 'option': option, 'trajectory': trajectory,
                    'u1_demand_peak': round(float(log['demand'][:, 0].max()), 1),
                    'rotor_clipped_s': float(beyond.saturated_samples(log, top).sum()
                                             / scenario.sim.control_rate),
                    'max_tilt_deg': round(float(beyond.tilt_degrees(log['state']).max()), 1),
                    'rmse_3d_after_10s': float(np.sqrt(np.mean(error[late] ** 2)))})
                print(json.dumps(rows[-1]), flush=True)


if __name__ == '__main__':
    main()
