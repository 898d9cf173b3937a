"""A scenario as node parameters: every key is a parameter the node declares and accepts, for
lockstep and wall-clock runs; what lockstep cannot run is refused with the reason."""
from __future__ import annotations

import pytest
import yaml

from fault_observer.observer_node import ObserverNode
from ftc_analysis.scenario import ScenarioError, from_dict
from ftc_bringup.recorder_node import RecorderNode
from ftc_bringup.system import NODES, node_parameters, params_file_text
from ftc_common.testing import params, ros_context
from ftc_controller.controller_node import ControllerNode
from manip_plant.plant_node import PlantNode
from netdelay_relay.relay_node import RelayNode

CLASSES = {'plant': PlantNode, 'relay': RelayNode, 'fault_observer': ObserverNode,
           'ftc_controller': ControllerNode, 'recorder': RecorderNode}


@pytest.mark.parametrize('mode', ['lockstep', 'wall'])
@pytest.mark.parametrize('raw', [
    {'fault_estimate': 'observer', 'rates': {'publish': 200.0, 'control': 200.0}},
    {'controller': {'type': 'pd_comp', 'feedforward': 'printed', 'gains': {'Kk': [10, 10]}},
     'network': {'delay': 0.0}, 'fault_estimate': 'oracle'},
    {'plant': {'timed_commands': True}, 'rates': {'publish': 500.0, 'control': 500.0}}])
def test_every_parameter_is_declared_and_taken(tmp_path, mode, raw):
    scn = from_dict(raw)
    per_node = node_parameters(scn, str(tmp_path / 'bag'), mode)
    assert set(per_node) == {name for _, _, name in NODES}
    with ros_context() as (ctx, ex):
        for name, values in per_node.items():
            node = CLASSES[name](context=ctx, parameter_overrides=params(**values))
            for key, value in values.items():
                assert node.has_parameter(key), f'{name} does not declare {key}'
                got = node.get_parameter(key).value
                assert (list(got) if isinstance(value, list) else got) == value, (name, key)
            if name == 'recorder':
                node.close()
            node.destroy_node()
        text = params_file_text('plant', per_node['plant'])
        assert yaml.safe_load(text)['plant']['ros__parameters'] == per_node['plant']


@pytest.mark.parametrize('raw,reason', [
    ({'network': {'delay': 0.5, 'jitter': 0.1}}, 'jitter'),
    ({'network': {'delay': 0.5, 'drop_probability': 0.1}}, 'drop_probability'),
    ({'rates': {'publish': 1000.0, 'control': 500.0}}, 'rates.publish')])
def test_lockstep_refuses_with_the_reason(raw, reason):
    with pytest.raises(ScenarioError, match=reason):
        node_parameters(from_dict(raw), 'bag')


@pytest.mark.parametrize('rate', [100.0, 200.0, 500.0, 1000.0])
def test_timed_commands_act_where_the_controller_predicts(tmp_path, rate):
    """On the wall clock with plant.timed_commands the plant applies each stamped command at
    the instant the controller's act_time predicted for its tick: the same function on the
    same numbers (ftc_common.command_grid), for any tick time."""
    from hypothesis import given, settings, strategies as st

    from ftc_common.command_grid import WALL_CLOCK_TRANSIT, act_instant
    from ftc_controller.runtime import ControllerRuntime
    from manip_plant.runtime import PlantRuntime
    from manip_plant.params import SPEC as PLANT
    from ftc_controller.params import SPEC as CONTROLLER
    scn = from_dict({'plant': {'timed_commands': True},
                     'rates': {'publish': rate, 'control': rate}})
    p = node_parameters(scn, str(tmp_path / 'bag'), 'wall')
    plant = PlantRuntime(PLANT.resolve({k: v for k, v in p['plant'].items() if k in PLANT}))
    ctl = ControllerRuntime(CONTROLLER.resolve(
        {k: v for k, v in p['ftc_controller'].items() if k in CONTROLLER}))
    assert plant.timed_commands and plant.command_transit == WALL_CLOCK_TRANSIT
    assert ctl.loop.transit == WALL_CLOCK_TRANSIT

    @settings(max_examples=300, deadline=None)
    @given(st.integers(0, 10 ** 11))  # tick times in ns of plant time (up to 100 s)
    def agree(t_ns):
        t = t_ns * 1e-9
        assert ctl.loop.act_time(t) == act_instant(t, 1.0 / rate, plant.sim.h,
                                                   plant.command_transit)
    agree()
    # lockstep keeps the untimed path (its round is the timing)
    p = node_parameters(scn, str(tmp_path / 'bag'), 'lockstep')
    assert not p['plant'].get('timed_commands', False)
