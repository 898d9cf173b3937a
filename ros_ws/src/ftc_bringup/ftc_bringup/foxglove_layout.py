"""ftc-layout: the Foxglove layout for a run's bag (or the live view), built with foxglove-sdk's
typed layout classes and installed as share/ftc_bringup/foxglove/ftc.json.

    ftc-layout --check [--root DIR]   exit 1 if the checked-in ftc.json is not layout()'s
    ftc-layout --write [--root DIR]   rewrite it

DIR is the repository (default: $FTC_ROOT or the working directory). Panels, one row each:
per joint q with q_des and the tracking error e = q_des - q (the sign of ftc_analysis.metrics),
beside joint 1 the arm in a 3D panel with its desired pose as a ghost (live runs only: the live
view's URDF and transforms);
the fault f against f_hat with the observer's detection status; the relay's delay and the
commands u. Every other topic is one the runs' bags hold (ftc_bringup.system.RECORDED_TOPICS); the
two user scripts compute e and the delay inside Foxglove. JointState series are placed at their
header stamps (the sample's time: f_hat then lines up with f, not td behind it).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import foxglove.layouts as fl

from manip_model.urdf_arm import TWO_LINK_ROOT

from .live import DESCRIPTION, GHOST_PREFIX

LAYOUT_FILE = Path('ros_ws/src/ftc_bringup/foxglove/ftc.json')  # under the repository
JOINTS = 2

STATES = '/joint_states'
COMMANDS = '/ftc_controller/command_stamped'  # effort u, position q_des, velocity dq_des
DELAYED = '/joint_states_delayed'
TRUE_FAULT = '/plant/true_fault'             # effort: N f per joint
F_HAT = '/fault_observer/fault_estimate'     # effort: N f_hat per joint
DIAGNOSTICS = '/diagnostics'
OBSERVER_STATUS = 'fault_observer'           # its DiagnosticStatus name (observer_node)
RELAY_STATUS = 'netdelay_relay: relay'       # the relay's (relay_node, node name 'relay')
DETECTION = (f'{DIAGNOSTICS}.status[:]{{name=="{OBSERVER_STATUS}"}}'
             '.values[:]{key=="status"}.value')
# fault_observer.observer's detection states
DETECTION_STATES = (('no_fault', '#2ca02c'), ('fault_detected', '#d62728'),
                    ('estimate_saturated', '#ff7f0e'))

ERROR_TOPIC = '/studio_script/tracking_error'
DELAY_TOPIC = '/studio_script/relay_delay'
COLOURS = ('#1f77b4', '#d62728', '#2ca02c')

# Foxglove reads `inputs` and `output` from the source text: both must stay string literals.
# A nested {sec, nsec} type is a ROS time to it, so `header.stamp` can place the series.
TRACKING_ERROR_SCRIPT = f"""\
// e = q_des - q per joint [rad] at each {STATES} sample (ftc_analysis.metrics' sign).
// q_des, dq_des: position and velocity of {COMMANDS} at its tick. The sample for a
// tick arrives before the command for it, so the newest reference is carried to the sample's
// stamp along its slope: q_des(t) ~ q_des(t_c) + dq_des(t_c) (t - t_c).
type Time = {{ sec: number; nsec: number }};
type Output = {{ header: {{ stamp: Time; frame_id: string }}; e: number[] }};
type Stamp = {{ sec: number; nsec?: number; nanosec?: number }};
type Joints = {{
  header: {{ stamp: Stamp }};
  position: ArrayLike<number>;
  velocity: ArrayLike<number>;
}};
type Event = {{ topic: string; receiveTime: Time; message: unknown }};

export const inputs = ["{STATES}", "{COMMANDS}"];
export const output = "{ERROR_TOPIC}";

// [s] the longest the reference is carried: its curvature (< 0.5 rad/s^2) then adds < 1e-3 rad
const MAX_GAP = 0.05;

let ref: {{ t: number; q: number[]; dq: number[] }} | undefined;

function nsecOf(s: Stamp): number {{
  return s.nsec !== undefined ? s.nsec : s.nanosec !== undefined ? s.nanosec : 0;
}}

export default function script(event: Event): Output | undefined {{
  const m = event.message as Joints;
  const s = m.header.stamp;
  const t = s.sec + nsecOf(s) * 1e-9;
  if (event.topic === "{COMMANDS}") {{
    // empty position: no command at that tick, the last reference stands (until MAX_GAP)
    if (m.position.length >= {JOINTS} && m.velocity.length >= {JOINTS}) {{
      ref = {{ t, q: Array.from(m.position), dq: Array.from(m.velocity) }};
    }}
    return undefined;
  }}
  const r = ref;
  if (r === undefined || Math.abs(t - r.t) > MAX_GAP || m.position.length < {JOINTS}) {{
    return undefined;
  }}
  const e: number[] = [];
  for (let i = 0; i < {JOINTS}; i++) {{
    e.push(r.q[i] + r.dq[i] * (t - r.t) - m.position[i]);
  }}
  return {{ header: {{ stamp: {{ sec: s.sec, nsec: nsecOf(s) }}, frame_id: "" }}, e }};
}}
"""

RELAY_DELAY_SCRIPT = f"""\
// The relay's delay [s]: measured = receive time - header stamp of each {DELAYED}
// sample (in a bag the receive time is the recorder's clock, sim time in lockstep runs; live,
// the live view's with sim_time), configured = the relay's 'delay' on {DIAGNOSTICS}
// (NaN until its first report).
type Time = {{ sec: number; nsec: number }};
type Output = {{ measured: number; configured: number }};
type Stamp = {{ sec: number; nsec?: number; nanosec?: number }};
type KeyValue = {{ key: string; value: string }};
type Status = {{ name: string; values: KeyValue[] }};
type Event = {{ topic: string; receiveTime: Time; message: unknown }};

export const inputs = ["{DELAYED}", "{DIAGNOSTICS}"];
export const output = "{DELAY_TOPIC}";

let configured = NaN;

export default function script(event: Event): Output | undefined {{
  if (event.topic === "{DIAGNOSTICS}") {{
    const statuses = (event.message as {{ status: Status[] }}).status;
    for (const st of statuses) {{
      if (st.name !== "{RELAY_STATUS}") continue;
      for (const kv of st.values) {{
        if (kv.key === "delay") configured = Number(kv.value);
      }}
    }}
    return undefined;
  }}
  const s = (event.message as {{ header: {{ stamp: Stamp }} }}).header.stamp;
  const nsec = s.nsec !== undefined ? s.nsec : s.nanosec !== undefined ? s.nanosec : 0;
  const rx = event.receiveTime;
  return {{ measured: rx.sec - s.sec + (rx.nsec - nsec) * 1e-9, configured }};
}}
"""


def _plot(title: str, unit: str, series: list[fl.PlotSeries]) -> fl.PlotPanel:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=series, y_axis_label=unit, is_synced=True, show_legend=True,
        legend_display='floating', show_plot_values_in_legend=True))


def _series(path: str, label: str, colour: str, stamped: bool = True,
            style: str = 'solid') -> fl.PlotSeries:
    # stamped: at the message's header stamp (the sample's time), else at its receive time
    return fl.PlotSeries(value=path, label=label, color=colour, line_style=style,
                         timestamp_method='headerStamp' if stamped else 'receiveTime')


def _row(*panels, proportions=None) -> fl.SplitContainer:
    proportions = proportions or (1,) * len(panels)
    return fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=w, content=p) for w, p in zip(proportions, panels)])


def _joint_row(j: int) -> fl.SplitContainer:
    n = j + 1
    tracking = _plot(f'joint {n}: q{n}, q_des{n} [rad]', 'rad', [
        _series(f'{STATES}.position[{j}]', f'q{n}', COLOURS[0]),
        _series(f'{COMMANDS}.position[{j}]', f'q_des{n}', COLOURS[1], style='dashed')])
    error = _plot(f'joint {n}: tracking error e{n} = q_des{n} - q{n} [rad]', 'rad', [
        _series(f'{ERROR_TOPIC}.e[{j}]', f'e{n}', COLOURS[0])])
    return _row(tracking, error)


def _fault_row() -> fl.SplitContainer:
    series = []
    for j in range(JOINTS):
        n = j + 1
        # both as torque per joint, N f and N f_hat (with N = [1, 1]^T: f on each)
        series += [_series(f'{TRUE_FAULT}.effort[{j}]', f'(N f){n} (true)', 'black'),
                   _series(f'{F_HAT}.effort[{j}]', f'(N f_hat){n}', COLOURS[1],
                           style='dashed')]
    fault = _plot('fault N f and estimate N f_hat per joint [N m]', 'N m', series)
    rules = [fl.IndicatorRule(operator='=', raw_value=name, color=colour, label=name)
             for name, colour in DETECTION_STATES]
    now = fl.IndicatorPanel(title='fault detection (now)', config=fl.IndicatorConfig(
        path=DETECTION, style='background', rules=rules, fallback_color='#7f7f7f',
        fallback_label='no observer status yet'))
    history = fl.StateTransitionsPanel(title='fault detection', config=fl.StateTransitionsConfig(
        is_synced=True, paths=[fl.StateTransitionsSeries(
            value=DETECTION, label='observer status', timestamp_method='receiveTime',
            custom_states=fl.StateTransitionsDiscreteCustomStates(states=[
                fl.StateTransitionsDiscreteCustomState(value=name, label=name, color=colour)
                for name, colour in DETECTION_STATES]))]))
    status = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(proportion=1, content=now), fl.SplitItem(proportion=2, content=history)])
    return _row(fault, status, proportions=(2, 1))


def _network_row() -> fl.SplitContainer:
    delay = _plot(f'relay delay: receive time - stamp of {DELAYED} [s]', 's', [
        _series(f'{DELAY_TOPIC}.measured', 'measured', COLOURS[0], stamped=False),
        _series(f'{DELAY_TOPIC}.configured', 'configured td', 'black', stamped=False,
                style='dashed')])
    commands = _plot('commands u [N m]', 'N m', [
        _series(f'{COMMANDS}.effort[{j}]', f'u{j + 1}', COLOURS[j]) for j in range(JOINTS)])
    return _row(delay, commands)


def _arm_panel() -> fl.ThreeDeePanel:
    """The arm (solid) and its desired pose (a ghost) from the live view's URDF and
    transforms (ftc_bringup.live_view, `robot`): on a live run only, the bags hold neither."""
    def urdf(instance: str, label: str, prefix: str, opacity: float, colour: str):
        return fl.BaseRendererUrdfLayerSettings(
            visible=True, instance_id=instance, layer_id='foxglove.Urdf', label=label,
            source_type='topic', topic=DESCRIPTION, frame_prefix=prefix,
            control_mode='transforms', display_mode='auto', fallback_color=colour,
            opacity=opacity)
    return fl.ThreeDeePanel(title='the arm (live view): q solid, q_des ghost',
                            config=fl.ThreeDeeConfig(
                                follow_tf=TWO_LINK_ROOT, layers={
                                    'arm': urdf('arm', 'arm (q)', '', 1.0, COLOURS[0]),
                                    'ghost': urdf('ghost', 'desired (q_des)', GHOST_PREFIX,
                                                  0.35, COLOURS[1])}))


def layout() -> fl.Layout:
    """The layout: a column of rows (joint 1 beside the arm in 3D, joint 2, fault, delay and
    commands)."""
    rows = [_row(_joint_row(0), _arm_panel(), proportions=(2, 1))] + [
        _joint_row(j) for j in range(1, JOINTS)] + [_fault_row(), _network_row()]
    return fl.Layout(
        content=fl.SplitContainer(direction='column', items=[
            fl.SplitItem(proportion=1, content=r) for r in rows]),
        user_scripts={
            'tracking_error': fl.UserScript(name='tracking error e = q_des - q',
                                            source_code=TRACKING_ERROR_SCRIPT),
            'relay_delay': fl.UserScript(name='relay delay', source_code=RELAY_DELAY_SCRIPT)})


def layout_text() -> str:
    """What ftc.json holds: layout() as JSON, indented, keys sorted (a stable diff)."""
    return json.dumps(json.loads(layout().to_json()), indent=2, sort_keys=True) + '\n'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='ftc-layout', description=__doc__.split('\n\n')[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument('--check', action='store_true')
    mode.add_argument('--write', action='store_true')
    ap.add_argument('--root', default=os.environ.get('FTC_ROOT', '.'))
    args = ap.parse_args(argv)
    path = Path(args.root) / LAYOUT_FILE
    text = layout_text()
    current = path.read_text() if path.exists() else None
    if args.write:
        path.parent.mkdir(parents=True, exist_ok=True)
        if current != text:
            path.write_text(text)
        print(f"ftc-layout: {path} {'rewritten' if current != text else 'unchanged'}")
        return 0
    if current != text:
        print(f'ftc-layout: {path} is not what layout() gives (run ftc-layout --write)',
              file=sys.stderr)
        return 1
    print(f'ftc-layout: {path} is up to date')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
