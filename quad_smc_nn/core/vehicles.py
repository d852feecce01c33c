"""
Vehicle presets: real airframes, every value cited (docs/vehicles.md has the table).

A preset is a fragment of a scenario: the ``vehicle`` group, the rotor lag
(``sim.motor_time_constant``) and the gains shipped for it (``smc``, and ``pid`` for
the Hummingbird: found by ``quad_tune``, docs/vehicles.md says with which command). Applying one
(``vehicle.preset``, ``--vehicle``) sets every field any preset carries: its own
value, else the default; a value given after it overrides it. Plain data here: the
groups that check it import this module, not the other way round.
"""

from typing import Any, Dict, Mapping, NamedTuple, Tuple


class Preset(NamedTuple):
    """One airframe: a one-line description, its sources, and the sections it sets."""

    doc: str
    sources: Tuple[Tuple[str, str], ...]  # (what, where it comes from)
    sections: Mapping[str, Mapping[str, Any]]


ROTORPY = 'https://github.com/spencerfolk/rotorpy'
PRESETS: Dict[str, Preset] = {
    'paper': Preset(
        "the paper's vehicle (Table 1; SPEC 5): 2 kg, 0.45 m arms", (
            ('every value', "the paper's Table 1 and SPEC 5 (the defaults of the vehicle "
             'group), Table 2 gains'),),
        {}),
    'crazyflie': Preset(
        'Bitcraze Crazyflie 2.x: 30 g, 43 mm arms', (
            ('mass, ixx, iyy, izz, arm_length', f'{ROTORPY} rotorpy/vehicles/crazyflie_params.py'
             ' (mass 0.03 kg, I 1.43e-5 / 1.43e-5 / 2.89e-5 kg m^2, d 0.043 m)'),
            ('thrust_coefficient, drag_coefficient', 'Forster, "System Identification of the '
             'Crazyflie 2.0 Nano Quadrocopter", ETH Zurich 2015, as RotorPy gives them (k_eta '
             '2.3e-8 N/(rad/s)^2, k_m 7.8e-10 N m/(rad/s)^2)'),
            ('thrust_to_weight', 'RotorPy rotor_speed_max 2500 rad/s: 4 k_eta w_max^2 / (m g)'),
            ('sim.motor_time_constant', 'Eschmann et al., "Data-Driven System Identification '
             'of Quadrotors Subject to Motor Delays", 2024, as RotorPy gives it (tau_m 0.072 s)'),
            ('kfa*, kft*, rotor_inertia', 'none in the source: 0 (RotorPy c_D = 0)'),
            ('smc.* (the gains shipped)', 'quad_tune --vehicle crazyflie --controller smc '
             '--kinds nominal paper --train-seeds 1 --holdout-seeds 1 --trials 24: its best, '
             'trial 23 (docs/vehicles.md); Table 2 leaves plain SMC failing every flight')),
        {'vehicle': {'mass': 0.03, 'ixx': 1.43e-5, 'iyy': 1.43e-5, 'izz': 2.89e-5,
                     'arm_length': 0.043, 'thrust_coefficient': 2.3e-8,
                     'drag_coefficient': 7.8e-10,
                     'thrust_to_weight': 4 * 2.3e-8 * 2500.0 ** 2 / (0.03 * 9.81),
                     'kfax': 0.0, 'kfay': 0.0, 'kfaz': 0.0, 'kftx': 0.0, 'kfty': 0.0,
                     'kftz': 0.0, 'rotor_inertia': 0.0},
         'sim': {'motor_time_constant': 0.072},
         'smc': {'eps_z': 0.2508472186065988, 'eps_phi': 2.480690197321527,
                 'eps_theta': 3.450587282722778, 'eps_psi': 3.705210983144524,
                 'w_z': 12.856943469585167, 'w_phi': 18.900384750949474,
                 'w_theta': 14.41840898092327, 'w_psi': 26.558601301561993,
                 'eta_z': 0.004626040584699643, 'eta_phi': 0.02008952797342141,
                 'eta_theta': 0.02447387363627013, 'eta_psi': 0.004861209004554117,
                 'eps_min': 0.08936806138718768, 'eps_max': 80.70378617080293,
                 'w_min': 0.1251542684815303, 'w_max': 136.49438166171964,
                 'k1': 3.198035104839871, 'k2': 10.728731434177268, 'k3': 9.389141811865533,
                 'k4': 5.1745870665274065, 'k5': 0.9642315129814708, 'k6': 3.8419442932689734,
                 'alpha_x': 1.3317280451698448, 'alpha_y': 0.584847377835376,
                 'eps_position': 0.30346868294944174}}),
    'hummingbird': Preset(
        'AscTec Hummingbird (as in RotorS): 0.5 kg, 0.17 m arms', (
            ('mass, ixx, iyy, izz, arm_length, thrust_coefficient, drag_coefficient',
             f'{ROTORPY} rotorpy/vehicles/hummingbird_params.py (0.5 kg, I 3.65e-3 / 3.68e-3 '
             '/ 7.03e-3 kg m^2, d 0.17 m, k_eta 5.57e-6 N/(rad/s)^2, k_m 1.36e-7 N m/(rad/s)^2;'
             ' its sources: the UNM thesis and IEEE 7991501 it cites)'),
            ('thrust_to_weight', 'RotorPy rotor_speed_max 1500 rad/s: 4 k_eta w_max^2 / (m g)'),
            ('sim.motor_time_constant', 'RotorPy tau_m 0.005 s'),
            ('kftx, kfty, kftz', 'RotorPy parasitic drag c_D 0.5e-2, 0.5e-2, 1e-2 N/(m/s)^2, '
             'quadratic there, linear here: taken at 1 m/s (N s/m)'),
            ('kfa*, rotor_inertia', 'none in the source: 0'),
            ('smc.* (the gains shipped)', 'quad_tune --vehicle hummingbird --controller smc_nn '
             '--kinds nominal paper --train-seeds 1 --holdout-seeds 1 --trials 24: its best, '
             'trial 18 (docs/vehicles.md)'),
            ('pid.* (the gains shipped)', 'quad_tune --vehicle hummingbird --controller pid '
             '--objective cells --kinds nominal paper --train-seeds 1 --holdout-seeds 1 '
             '--trials 24: its best, trial 22 (docs/vehicles.md)')),
        {'vehicle': {'mass': 0.5, 'ixx': 3.65e-3, 'iyy': 3.68e-3, 'izz': 7.03e-3,
                     'arm_length': 0.17, 'thrust_coefficient': 5.57e-6,
                     'drag_coefficient': 1.36e-7,
                     'thrust_to_weight': 4 * 5.57e-6 * 1500.0 ** 2 / (0.5 * 9.81),
                     'kfax': 0.0, 'kfay': 0.0, 'kfaz': 0.0, 'kftx': 0.5e-2, 'kfty': 0.5e-2,
                     'kftz': 1e-2, 'rotor_inertia': 0.0},
         'sim': {'motor_time_constant': 0.005},
         'smc': {'eps_z': 1.2473175586330068, 'eps_phi': 2.7015681672578444,
                 'eps_theta': 5.66824223128676, 'eps_psi': 0.8799047839932697,
                 'w_z': 24.724100712801118, 'w_phi': 9.491243200746379,
                 'w_theta': 27.238799472117094, 'w_psi': 12.352560039449731,
                 'eta_z': 0.010835756369038023, 'eta_phi': 0.008294164031911007,
                 'eta_theta': 0.005790681350970225, 'eta_psi': 0.03415482331240503,
                 'eps_min': 0.07489803111974817, 'eps_max': 15.70532809001616,
                 'w_min': 0.18817755432788824, 'w_max': 120.8718058499834,
                 'k1': 17.610236543648472, 'k2': 6.664126550309729, 'k3': 33.009621485378965,
                 'k4': 0.6141545942100874, 'k5': 6.2478806587882465, 'k6': 3.391232702473015,
                 'alpha_x': 3.001237922166982, 'alpha_y': 1.7404449884113438,
                 'eps_position': 2.045865439019156},
         'pid': {'position_kp': 13.950383787012047, 'position_ki': 6.89097594235037,
                 'position_kd': 9.16085452266742, 'attitude_kp': 949.7808156446292,
                 'attitude_kd': 16.311731757987335, 'integral_limit': 3.741771244705712}}),
}
PRESET = 'paper'  # the default: the reproduction


def carried() -> Dict[str, Tuple[str, ...]]:
    """Return, per section, the fields any preset sets (a preset resets the others' too)."""
    out: Dict[str, Dict[str, None]] = {}
    for preset in PRESETS.values():
        for section, values in preset.sections.items():
            out.setdefault(section, {}).update(dict.fromkeys(values))
    return {k: tuple(v) for k, v in out.items()}
