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
