"""Every documented scenario key can be set with --set (and in campaigns), whatever the base
file holds; a key that is no scenario's, or no component's, is refused with its name."""
from __future__ import annotations

import pytest

from ftc_analysis.components import component_parameters
from ftc_analysis.scenario import ScenarioError, from_dict


def test_observer_and_gain_keys_are_settable_on_a_base_without_them():
    scn = from_dict({}).with_changes(**{'observer.design': 'certified',
                                        'observer.jump_detection': True,
                                        'controller.gains.KP': [25.0, 35.0]})
    params = component_parameters(scn)
    assert params['fault_observer']['design'] == 'certified'
    assert params['fault_observer']['jump_detection'] is True
    assert params['ftc_controller']['pdsmc.KP'] == [25.0, 35.0]
    # the same as the file holding them
    same = from_dict({'observer': {'design': 'certified', 'jump_detection': True},
                      'controller': {'gains': {'KP': [25.0, 35.0]}}})
    assert component_parameters(same) == params


@pytest.mark.parametrize('key,match', [
    ('network.latency', 'unknown key network.latency'),
    ('plant.fault_case.x', 'unknown key plant.fault_case.x'),
    ('nonsense.delay', 'unknown key nonsense.delay')])
def test_a_key_that_is_no_scenarios_is_refused(key, match):
    with pytest.raises(ScenarioError, match=match):
        from_dict({}).with_changes(**{key: 1.0})


def test_an_observer_key_that_is_no_parameter_is_refused_by_name():
    scn = from_dict({}).with_changes(**{'observer.no_such_gain': 1.0})
    with pytest.raises(ScenarioError, match='no_such_gain'):
        component_parameters(scn)


def test_the_real_arm_keys_reach_the_plant_and_the_model_keys_the_others():
    scn = from_dict({'plant': {'arm': {'m2': 1.3}, 'payload': {'mass': 0.5, 'time': 40.0},
                               'friction': {'viscous': [0.5, 0.4], 'coulomb': [1.0, 0.9]},
                               'sensors': {'velocity_noise': 0.01}},
                     'model': {'arm': {'l1': 0.95}}, 'seed': 7})
    p = component_parameters(scn)
    plant = p['plant']
    assert (plant['m2'], plant['payload_mass'], plant['payload_time']) == (1.3, 0.5, 40.0)
    assert plant['viscous_friction'] == [0.5, 0.4] and plant['coulomb_friction'] == [1.0, 0.9]
    assert plant['velocity_noise'] == 0.01 and plant['sensor_seed'] == 7
    assert plant['l1'] == 1.0  # the true arm keeps the paper's length
    for node in ('ftc_controller', 'fault_observer'):  # the model: l1 changed, m2 the paper's
        assert p[node]['model_l1'] == 0.95 and p[node]['model_m2'] == 1.0, node


@pytest.mark.parametrize('changes,match', [
    ({'plant.arm.m2': -1.0}, 'plant.arm.m2 must be a positive number'),
    ({'plant.arm.l1': 0.0}, 'plant.arm.l1 must be a positive number'),
    ({'model.arm.m1': float('nan')}, 'model.arm.m1 must be a positive number'),
    ({'plant.sensors.velocity_noise': -0.01}, 'plant.sensors.velocity_noise must be'),
    ({'plant.sensors.position_resolution': -1e-4}, 'plant.sensors.position_resolution'),
    ({'plant.friction.viscous': [0.5, -0.1]}, 'plant.friction.viscous must be two numbers'),
    ({'plant.friction.coulomb': [1.0]}, 'plant.friction.coulomb must be two numbers'),
    ({'plant.friction.coulomb_velocity': 0.0}, 'plant.friction.coulomb_velocity'),
    ({'plant.payload.mass': -1.0}, 'plant.payload.mass must keep m2 \\+ mass > 0'),
    ({'plant.payload.time': -3.0}, 'plant.payload.time must be a number >= 0'),
])
def test_a_non_physical_arm_or_sensor_is_refused_with_its_key(changes, match):
    with pytest.raises(ScenarioError, match=match):
        from_dict({}).with_changes(**changes)


def test_the_learning_keys_reach_the_observer_and_the_controller_from_a_file_or_set():
    raw = {'fault_estimate': 'observer',
           'model': {'learn': True, 'identification': {'lam': 2.0, 'settled_std': 0.1},
                     'friction': {'viscous': [0.2, 0.3]}}}
    p = component_parameters(from_dict(raw))
    o, c = p['fault_observer'], p['ftc_controller']
    assert o['learn_model'] is True and c['model_source'] == 'observer'
    assert o['identification.lam'] == 2.0 and o['identification.settled_std'] == 0.1
    assert o['model_viscous_friction'] == c['model_viscous_friction'] == [0.2, 0.3]
    by_set = from_dict({'fault_estimate': 'observer'}).with_changes(**{
        'model.learn': True, 'model.identification.lam': 2.0,
        'model.identification.settled_std': 0.1, 'model.friction.viscous': [0.2, 0.3]})
    assert component_parameters(by_set) == p


@pytest.mark.parametrize('raw,match', [
    ({'model': {'learn': True}}, 'model.learn needs fault_estimate: observer'),
    ({'model': {'friction': {'coulomb': [-1.0, 0.0]}}}, 'model.friction.coulomb must be two'),
    ({'fault_estimate': 'observer', 'model': {'learn': True, 'identification': {'lamb': 2}}},
     'unknown key model.identification.lamb'),
    ({'fault_estimate': 'observer', 'model': {'learn': True, 'identification': {'lam': -2}}},
     'identification.lam'),
])
def test_a_bad_learning_key_is_refused_with_its_name(raw, match):
    with pytest.raises(ScenarioError, match=match):
        component_parameters(from_dict(raw))
