"""The Foxglove layout (ftc_bringup.foxglove_layout) names only what the runs' bags hold: the
checked-in ftc.json is layout()'s output; every topic a panel or a user script reads is one of
ftc_bringup.system.RECORDED_TOPICS; every field a panel reads exists in the message type the
recorder writes for that topic (rosbags' typestore, the one bag.py writes with), its indices
within what the nodes publish, and its diagnostics filters name statuses and keys the nodes
really report.

No existing test leaves a lockstep bag to reuse cheaply (tests/test_system_run.py's runs are a
module fixture of whole graph runs), so the fields are checked against the types, not a bag.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Nodetype

from fault_observer.observer import FAULT_DETECTED, NO_FAULT, SATURATED
from fault_observer.observer_node import ObserverNode
from fault_observer.params import SPEC as OBSERVER_SPEC
from ftc_bringup import foxglove_layout as fx
from ftc_bringup.live import DESCRIPTION, GHOST_PREFIX
from ftc_bringup.system import RECORDED_TOPICS, TOPIC_TYPES
from ftc_common.testing import ros_context
from netdelay_relay.relay_node import RelayNode

ROOT = Path(__file__).resolve().parents[4]
SCRIPT_PREFIX = '/studio_script/'
# (field name, literal) of a {field==literal} filter; a [index] or [a:b] slice; a .field
TOKEN = re.compile(r'\.(?P<field>\w+)|\[(?P<index>\d+|\d*:\d*)\]'
                   r'|\{(?P<key>\w+)==(?P<literal>"[^"]*"|\'[^\']*\'|-?[\d.]+)\}')
NUMERIC = {'float32', 'float64', 'int8', 'int16', 'int32', 'int64', 'uint8', 'uint16',
           'uint32', 'uint64', 'byte', 'octet', 'char', 'bool', 'boolean'}


def _widths() -> dict[str, int]:
    """How many entries the nodes put in each JointState topic's arrays."""
    p = OBSERVER_SPEC.resolve()
    joints = len(p['joint_names'])
    return {t: joints for t in RECORDED_TOPICS if TOPIC_TYPES[t].endswith('JointState')}


def topic_of(path: str) -> str:
    """The topic of a message path: the leading /... before the first '.', '{' or '['."""
    return re.match(r'/[^.{\[]*', path).group(0)


def panel_paths(layout: dict) -> list[tuple[str, str]]:
    """(panel type, message path) of every string under the layout's panels that is one."""
    out: list[tuple[str, str]] = []

    def walk(node, panel: str) -> None:
        if isinstance(node, dict):
            panel = node.get('panelType', panel)
            for v in node.values():
                walk(v, panel)
        elif isinstance(node, list):
            for v in node:
                walk(v, panel)
        elif isinstance(node, str) and node.startswith('/'):
            out.append((panel, node))

    walk(layout['content'], '')
    return out


def recorded_paths(layout: dict) -> list[tuple[str, str]]:
    """panel_paths but the 3D panel's (ThreeDee): it draws the live view's own channels (the
    URDF and the transforms of ftc_bringup.live_view), which no bag holds."""
    return [(panel, path) for panel, path in panel_paths(layout) if panel != 'ThreeDee']


def scripts(layout: dict) -> dict[str, tuple[list[str], str, str]]:
    """{output topic: (inputs, Output type text, source)} of the layout's user scripts, read
    as Foxglove reads them (string literals)."""
    out = {}
    for s in layout['userScripts'].values():
        src = s['sourceCode']
        inputs = re.search(r'^export const inputs = \[([^\]]*)\];', src, re.M)
        output = re.search(r'^\s*export\s+const\s+output\s*=\s*("([^"]+)"|\'([^\']+)\')', src,
                           re.M)
        declared = re.search(r'^type Output = \{(.*)\};$', src, re.M)
        assert inputs and output and declared, f'{s["name"]}: inputs, output, type Output'
        out[output.group(2) or output.group(3)] = (
            re.findall(r'"([^"]+)"', inputs.group(1)), declared.group(1), src)
    return out


def _top_level_fields(declared: str) -> set[str]:
    while re.search(r'\{[^{}]*\}', declared):
        declared = re.sub(r'\{[^{}]*\}', '', declared)
    return set(re.findall(r'(\w+)\??\s*:', declared))


def check_fields(path: str, store, widths: dict[str, int], numeric: bool) -> list[tuple]:
    """Walk `path` through the fields of its topic's recorded type; returns its filters as
    (message type, field, literal). Fails on a field, index or filter the type does not have,
    or on a path that does not end at a value (a number if `numeric`)."""
    topic = topic_of(path)
    rest = path[len(topic):]
    state = (Nodetype.NAME, TOPIC_TYPES[topic])
    field, filters, pos = None, [], 0
    while pos < len(rest):
        m = TOKEN.match(rest, pos)
        assert m, f'{path}: cannot parse {rest[pos:]!r}'
        pos = m.end()
        kind, detail = state
        if m['field'] is not None:
            assert kind == Nodetype.NAME, f'{path}: .{m["field"]} on a non-message'
            fields = dict(store.fielddefs[detail][1])
            assert m['field'] in fields, f'{path}: {detail} has no field {m["field"]!r}'
            field, state = m['field'], fields[m['field']]
        elif m['index'] is not None:
            assert kind in (Nodetype.SEQUENCE, Nodetype.ARRAY), f'{path}: [] on a non-array'
            if m['index'].isdigit():
                i = int(m['index'])
                if kind == Nodetype.ARRAY:
                    assert i < detail[1], f'{path}: index {i} beyond {detail[1]}'
                elif TOPIC_TYPES[topic].endswith('JointState'):
                    assert i < widths[topic], \
                        f'{path}: {topic}.{field} holds {widths[topic]} entries'
            state = detail[0]
        else:
            assert kind == Nodetype.NAME, f'{path}: a filter on a non-message'
            fields = dict(store.fielddefs[detail][1])
            assert m['key'] in fields, f'{path}: {detail} has no field {m["key"]!r}'
            filters.append((detail, m['key'], m['literal'].strip('"\'')))
    kind, detail = state
    assert kind == Nodetype.BASE, f'{path}: ends at a {kind.name}, not a value'
    assert not numeric or detail[0] in NUMERIC, f'{path}: a {detail[0]} in a plot'
    return filters


@pytest.fixture(scope='module')
def layout() -> dict:
    return json.loads((ROOT / fx.LAYOUT_FILE).read_text())


@pytest.fixture(scope='module')
def statuses() -> dict[str, set[str]]:
    """{DiagnosticStatus name: its value keys} as the observer and relay nodes report them."""
    with ros_context() as (ctx, ex):
        nodes = [ObserverNode(context=ctx), RelayNode(context=ctx)]
        out = {st.name: {kv.key for kv in st.values}
               for node in nodes for st in node._diagnostics()}
        for node in nodes:
            node.destroy_node()
    return out


def test_the_checked_in_layout_is_layouts_output(layout):
    assert fx.main(['--check', '--root', str(ROOT)]) == 0
    assert layout == json.loads(fx.layout().to_json())
    assert layout['version'] == 1 and layout['content']['type'] == 'split'


def test_the_3d_panel_reads_the_live_views_arm_only(layout):
    three_d = {p for panel, p in panel_paths(layout) if panel == 'ThreeDee'}
    assert three_d == {DESCRIPTION}  # its two URDF layers; the transforms come as TF
    found = []

    def walk(node):
        if isinstance(node, dict):
            if node.get('panelType') == 'ThreeDee':
                found.append(node['config'])
            for v in node.values():
                walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    walk(layout['content'])
    assert len(found) == 1
    layers = found[0]['layers'].values()
    assert sorted(layer['framePrefix'] for layer in layers) == ['', GHOST_PREFIX]
    assert {layer['controlMode'] for layer in layers} == {'transforms'}


def test_every_topic_is_recorded_or_a_script_output(layout):
    outputs = scripts(layout)
    used = {topic_of(p) for _, p in recorded_paths(layout)}
    # what the layout is for: a test that saw no paths would pass on anything
    assert {'/joint_states', '/ftc_controller/command_stamped', '/plant/true_fault',
            '/fault_observer/fault_estimate', '/diagnostics', *outputs} <= used
    for topic in used:
        assert topic in RECORDED_TOPICS or topic in outputs, f'{topic}: not in the bags'
    for output, (inputs, declared, _) in outputs.items():
        assert output.startswith(SCRIPT_PREFIX) and output not in RECORDED_TOPICS
        assert inputs and set(inputs) <= set(RECORDED_TOPICS), f'{output}: inputs {inputs}'
    for _, path in panel_paths(layout):
        if topic_of(path) in outputs:
            field = re.match(r'\.(\w+)', path[len(topic_of(path)):])
            assert field and field.group(1) in _top_level_fields(outputs[topic_of(path)][1]), \
                f'{path}: not a field of the script\'s Output'


def test_every_field_exists_in_the_recorded_types(layout, statuses):
    store = get_typestore(Stores.ROS2_JAZZY)
    widths = _widths()
    outputs = scripts(layout)
    checked = 0
    for panel, path in recorded_paths(layout):
        if topic_of(path) in outputs:
            continue
        # a diagnostics filter: a status the nodes report, then one of that status's keys
        name = None
        for msgtype, key, literal in check_fields(path, store, widths, panel == 'Plot'):
            if (msgtype, key) == ('diagnostic_msgs/msg/DiagnosticStatus', 'name'):
                assert literal in statuses, f'{path}: no status named {literal!r}'
                name = literal
            elif (msgtype, key) == ('diagnostic_msgs/msg/KeyValue', 'key'):
                assert name is not None and literal in statuses[name], \
                    f'{path}: {name!r} reports no {literal!r}'
        checked += 1
    assert checked >= 10
    # the states the detection panels colour are the observer's
    assert {name for name, _ in fx.DETECTION_STATES} == {NO_FAULT, FAULT_DETECTED, SATURATED}
    # the relay-delay script reads the relay's 'delay' by name
    assert 'delay' in statuses[fx.RELAY_STATUS]
    assert f'"{fx.RELAY_STATUS}"' in outputs[fx.DELAY_TOPIC][2]


def _replace_first_path(layout: dict, panel_type: str, path: str) -> dict:
    """A copy of `layout` with the first message path of the first `panel_type` panel
    replaced by `path`."""
    bad = json.loads(json.dumps(layout))

    def walk(node) -> bool:
        if isinstance(node, dict):
            if node.get('panelType') == panel_type:
                config = node['config']
                if 'paths' in config:
                    config['paths'][0]['value'] = path
                else:
                    config['path'] = path
                return True
            return any(walk(v) for v in node.values())
        return isinstance(node, list) and any(walk(v) for v in node)

    assert walk(bad['content'])
    return bad


@pytest.mark.parametrize('panel, path, why', [
    ('Plot', '/joint_state.position[0]', 'not in the bags'),
    ('Plot', '/joint_states.positions[0]', 'no field'),
    ('Plot', '/joint_states.position[2]', 'holds 2 entries'),
    ('Plot', '/fault_observer/fault_estimate.effort[2]', 'holds 2 entries'),
    ('Plot', '/joint_states.header', 'not a value'),
    ('Plot', '/joint_states.name[0]', 'a string in a plot'),
    ('Plot', '/studio_script/tracking_error.error[0]', "not a field of the script's Output"),
    ('Indicator', '/diagnostics.status[:]{name=="fault_observers"}.values[:]{key=="status"}'
     '.value', 'no status named'),
    ('StateTransitions', '/diagnostics.status[:]{name=="fault_observer"}.values[:]'
     '{key=="state"}.value', 'reports no'),
    ('StateTransitions', '/diagnostics.status[:]{names=="fault_observer"}.values[:]'
     '{key=="status"}.value', 'has no field'),
])
def test_a_wrong_topic_or_field_fails(layout, statuses, panel, path, why):
    """The checks above fail on a panel that names what the bags do not hold."""
    bad = _replace_first_path(layout, panel, path)
    with pytest.raises(AssertionError, match=re.escape(why)):
        test_every_topic_is_recorded_or_a_script_output(bad)
        test_every_field_exists_in_the_recorded_types(bad, statuses)
