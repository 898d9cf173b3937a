"""The parameter specs are the one source: the installed configs and the tables of docs/parameters.md
agree with them, and every parameter a node accepts at run time takes effect (or is
refused with the reason); read-only ones cannot change."""
from __future__ import annotations

from pathlib import Path

import pytest
from rclpy.parameter import Parameter

from ftc_bringup.paramdocs import expected, specs
from ftc_common.paramspec import Param, ParamError, Spec
from ftc_common.testing import params, ros_context

ROOT = Path(__file__).resolve().parents[4]


def test_configs_and_parameter_tables_are_the_specs():
    for path, text in expected(ROOT).items():
        assert path.read_text() == text, f'{path} differs from the specs: ftc-params --write'


def test_every_spec_parameter_is_live_or_read_only_and_its_default_valid():
    for _, _, spec in specs():
        for p in spec:
            assert p.read_only or p.live, p.name
            assert p.validate(p.default) is None


def test_spec_refuses_bad_values_with_the_reason():
    spec = Spec('n', (Param('rate', 1.0, 'r', 'Hz', 0.5, 2.0),
                      Param('mode', 'a', 'm', choices=('a', 'b')),
                      Param('v', [0.0, 0.0], 'v')))
    for name, value, words in (('rate', 3.0, r'in \[0.5, 2\]'), ('rate', 'x', 'number'),
                               ('mode', 'c', 'one of'), ('v', [0.0, float('nan')], 'finite'),
                               ('nope', 1, 'unknown')):
        with pytest.raises(ParamError, match=words):
            spec.resolve({name: value})
    assert spec.resolve({'rate': 2.0})['rate'] == 2.0


def _node(kind: str, ctx):
    if kind == 'plant':
        from manip_plant.plant_node import PlantNode
        node = PlantNode(context=ctx, parameter_overrides=params(sim_time=True))
        return node, node.sim
    if kind == 'relay':
        from netdelay_relay.relay_node import RelayNode
        node = RelayNode(context=ctx, parameter_overrides=params(delay=0.5))
        return node, node.line
    from ftc_controller.controller_node import ControllerNode
    node = ControllerNode(context=ctx)
    return node, node.runtime


LIVE_VALUES = {'effort_limit': 50.0, 'command_timeout': 0.25, 'timeout_policy': 'zero_torque',
               'timeout_damping': 2.0, 'delay': 0.2, 'jitter': 0.1, 'drop_probability': 0.3,
               'stale_timeout': 0.5, 'real_time_factor': 2.0, 'max_stamp_offset': 30.0,
               'estimate_timeout': 1.0, 'command_limit': 500.0, 'timeout_stiffness': 50.0, 'stale_estimate_policy': 'zero', 'max_future_stamp': 0.5}


@pytest.mark.parametrize('kind', ['plant', 'relay', 'ftc_controller'])
def test_live_parameters_take_effect_and_read_only_ones_refuse(kind):
    spec = {s.node: s for _, _, s in specs()}[kind]
    with ros_context() as (ctx, _):
        node, target = _node(kind, ctx)
        try:
            live = [p for p in spec if not p.read_only]
            assert live, kind
            for p in live:
                value = LIVE_VALUES[p.name]
                r = node.set_parameters([Parameter(p.name, value=value)])[0]
                assert r.successful, (p.name, r.reason)
                if p.name == 'real_time_factor':
                    assert node.mode.real_time_factor == value
                else:
                    assert getattr(target, p.live) == value, p.name
            ro = next(p for p in spec if p.read_only and isinstance(p.default, float))
            r = node.set_parameters([Parameter(ro.name, value=ro.default * 2 + 1)])[0]
            assert not r.successful
        finally:
            node.destroy_node()


def test_relay_refuses_jitter_beyond_delay_at_run_time():
    from netdelay_relay.relay_node import RelayNode
    with ros_context() as (ctx, _):
        node = RelayNode(context=ctx, parameter_overrides=params(delay=0.1))
        r = node.set_parameters([Parameter('jitter', value=0.2)])[0]
        assert not r.successful and 'jitter' in r.reason and node.line.jitter == 0.0
        node.destroy_node()
