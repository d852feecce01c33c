"""Vehicle presets: valid, cited, applied under what is given, and the same for every tool."""

import argparse
import math

from bringup_scripts.scenario_args import add_scenario_options, scenario_from_args
import pytest
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.core.scenario import preset_sections, Scenario, SECTIONS
from quad_smc_nn.core.vehicles import carried, PRESET, PRESETS

OTHERS = sorted(set(PRESETS) - {PRESET})


@pytest.mark.parametrize('name', sorted(PRESETS))
def test_a_preset_sets_its_own_values_and_every_other_carried_field_to_its_default(name):
    scenario = Scenario().with_(vehicle={'preset': 'crazyflie'}).with_(vehicle={'preset': name})
    own = PRESETS[name].sections
    for section, fields in carried().items():
        group = scenario.section(section)
        for field in fields:
            expected = own.get(section, {}).get(field, getattr(SECTIONS[section](), field))
            assert getattr(group, field) == expected, (section, field)
    assert scenario.vehicle.preset == name


def test_the_paper_preset_is_the_reproduction_bit_for_bit():
    assert PRESET == 'paper' and Scenario().vehicle.preset == 'paper'
    assert Scenario().with_(vehicle={'preset': 'paper'}) == Scenario()
    assert PRESETS['paper'].sections == {}


@pytest.mark.parametrize('name, speed', [('crazyflie', 2500.0), ('hummingbird', 1500.0)])
def test_the_rotor_speed_limit_is_the_sources(name, speed):
    vehicle = Scenario().with_(vehicle={'preset': name}).vehicle
    assert math.isclose(vehicle.rotor_speed_max, speed, rel_tol=1e-12)


@pytest.mark.parametrize('name', OTHERS)
def test_every_value_a_preset_sets_is_cited(name):
    preset = PRESETS[name]
    cited = ' '.join(what for what, _ in preset.sources)
    for section, values in preset.sections.items():
        for field in values:
            full = field if section == 'vehicle' else f'{section}.{field}'
            wild = field.rstrip('xyz') + '*' if section == 'vehicle' else f'{section}.*'
            assert full in cited or wild in cited, (name, full)
    assert all(source for _, source in preset.sources)


def test_values_given_override_the_preset_in_any_order():
    a = Scenario().with_(vehicle={'mass': 0.04, 'preset': 'crazyflie'}, sim={'duration': 5.0})
    b = Scenario().with_(sim={'duration': 5.0}, vehicle={'preset': 'crazyflie', 'mass': 0.04})
    assert a == b and a.vehicle.mass == 0.04 and a.vehicle.ixx == 1.43e-5
    assert a.sim.duration == 5.0 and a.sim.motor_time_constant == 0.072
    later = Scenario().with_(sim={'motor_time_constant': 0.01}).with_(
        vehicle={'preset': 'crazyflie'})
    assert later.sim.motor_time_constant == 0.072  # a preset applied later sets it again


def test_an_unknown_preset_is_one_line():
    with pytest.raises(ParameterError, match=r"vehicle.preset: 'x500' is not one of paper, "):
        Scenario().with_(vehicle={'preset': 'x500'})


def _args(*argv):
    parser = argparse.ArgumentParser()
    add_scenario_options(parser, '60')
    return parser.parse_args(argv)


def test_the_vehicle_flag_lies_under_the_scenario_file_and_the_flags(tmp_path):
    path = tmp_path / 's.yaml'
    path.write_text('vehicle:\n  mass: 0.05\nsim:\n  motor_time_constant: 0.02\n')
    scenario = scenario_from_args(_args('--vehicle', 'crazyflie', '--scenario', str(path),
                                        '--set', 'vehicle.ixx=2.0e-5'))
    assert scenario.vehicle.preset == 'crazyflie' and scenario.vehicle.mass == 0.05
    assert scenario.sim.motor_time_constant == 0.02 and scenario.vehicle.ixx == 2e-5
    assert scenario.vehicle.izz == 2.89e-5
    with pytest.raises(ParameterError, match="vehicle.preset: 'x500'"):
        scenario_from_args(_args('--vehicle', 'x500'))


@pytest.mark.parametrize('name', sorted(PRESETS))
def test_a_preset_flight_is_recorded_and_read_back_as_it_flew(name):
    flown = Scenario().with_(vehicle={'preset': name}, smc={'k1': 12.0})
    assert Scenario.from_mapping(flown.as_dict()) == flown
    assert preset_sections(name)['vehicle']['mass'] == flown.vehicle.mass
