"""A scenario (ftc_analysis.scenario) as the ROS graph runs it: one parameter set per node,
in the `node_name: ros__parameters:` form of a --params-file. Pure.

The graph runs in lockstep sim time (the plant waits for the controller's answer at every
sample), so the result is a function of the scenario only: the same numbers on a fast or a
slow machine, and those of `ftc-sim` on the same scenario.
"""
from __future__ import annotations

from ftc_analysis.scenario import Scenario, ScenarioError

# What every bag of a run holds (the analysis reads these). Left out, as derived copies that
# cost the recorder a quarter of its CPU: /clock (the sample stamps), /ftc_controller/commands
# (the same numbers as command_stamped) and /fault_observer/fault_estimate (N f_hat).
RECORDED_TOPICS = (
    '/joint_states', '/joint_states_delayed', '/plant/true_fault', '/plant/true_disturbance',
    '/fault_observer/fault', '/fault_observer/residual', '/ftc_controller/command_stamped',
    '/diagnostics',
)
NODES = (  # (package, executable, node name)
    ('manip_plant', 'plant_node', 'plant'),
    ('netdelay_relay', 'relay_node', 'relay'),
    ('fault_observer', 'observer_node', 'fault_observer'),
    ('ftc_controller', 'controller_node', 'ftc_controller'),
    ('ftc_bringup', 'recorder_node', 'recorder'),
)
# A diverging arm is stopped by the plant itself well before its numbers overflow.
SAFETY_VELOCITY_LIMIT = 100.0  # rad/s


def check_lockstep(scn: Scenario) -> None:
    r, n = scn['rates'], scn['network']
    if r['publish'] != r['control']:
        raise ScenarioError('the ROS graph runs one control tick per sample: rates.publish '
                            f"({r['publish']:g}) must equal rates.control ({r['control']:g})")
    if n['jitter'] != 0.0 or n['drop_probability'] != 0.0:
        raise ScenarioError('lockstep runs need network.jitter = 0 and drop_probability = 0 '
                            '(the controller awaits the sample stamped t - td at each tick)')


def _f(x) -> float | list:
    return [float(v) for v in x] if isinstance(x, (list, tuple)) else float(x)


MODES = ('lockstep', 'wall')


def node_parameters(scn: Scenario, bag_dir: str, mode: str = 'lockstep') -> dict[str, dict]:
    """{node name: parameters} for the five nodes of a run of `scn`.

    mode 'lockstep': sim time, deterministic (see the module docstring). 'wall': every node on
    the wall clock at the scenario's rates, as on a real network; the numbers then depend on
    the machine (what bench/graph.py measures)."""
    if mode not in MODES:
        raise ScenarioError(f'mode must be one of {MODES}, got {mode!r}')
    if mode == 'lockstep':
        check_lockstep(scn)
    elif scn['rates']['publish'] != scn['rates']['control']:
        raise ScenarioError('rates.publish must equal rates.control')
    r, p, n, c = scn['rates'], scn['plant'], scn['network'], scn['controller']
    plant = {
        'use_sim_time': False, 'sim_time': True, 'real_time_factor': 0.0, 'lockstep': True,
        # /clock subscriptions before the start: the time sources of relay, observer,
        # controller and recorder, and the own ones of relay and controller
        'lockstep_peers': 6, 'lockstep_settle': 1.0, 'lockstep_state_subscribers': 2,
        'physics_rate': _f(r['physics']), 'publish_rate': _f(r['publish']),
        'truth_rate': _f(r['publish']), 'duration': _f(scn['duration']),
        'fault_case': int(p['fault_case']), 'fault_case3_form': p['fault_case3_form'],
        'fault_scale': _f(p['fault_scale']), 'fault_time_shift': _f(p['fault_time_shift']),
        'initial_position': _f(p['initial_position']),
        'initial_velocity': _f(p['initial_velocity']),
        'disturbance_bound': _f(p['disturbance_bound']), 'disturbance_seed': int(scn['seed']),
        'effort_limit': _f(p['effort_limit']),
        # as the reference simulation: no timeout policy before the first command (t < td)
        'command_timeout': 1e9,
        'safety_velocity_limit': SAFETY_VELOCITY_LIMIT,
    }
    relay = {
        'use_sim_time': True, 'input_topic': '/joint_states',
        'output_topic': '/joint_states_delayed', 'message_type': 'sensor_msgs/msg/JointState',
        'delay': _f(n['delay']), 'jitter': 0.0, 'drop_probability': 0.0,
        'seed': int(scn['seed']), 'reference_time': 'header_stamp', 'release_on_clock': True,
        'expected_rate': _f(r['publish']),
    }
    o = dict(scn['observer'])
    gains = o.get('gains', 'paper')
    observer = {
        'use_sim_time': True, 'gains_source': str(gains),
        'gamma_a': _f(o.get('gamma_a', 1000.0)), 'fmax': _f(o.get('fmax', 50.0)),
        'detection_threshold': _f(o.get('threshold', 1.0)),
        'detection_hold_time': _f(o.get('hold_time', 0.1)),
        'lmi_gamma': _f(o.get('lmi_gamma', 0.5)),
        'max_substep': _f(o.get('max_substep', 1e-3)),
        'input_step': _f(o.get('input_step', 1.0 / float(r['physics']))),
    }
    controller = {
        'use_sim_time': True, 'lockstep': True, 'lockstep_delay': _f(n['delay']),
        'lockstep_input_subscribers': 3,  # this node, the observer, the recorder
        'controller': c['type'], 'feedforward': c['feedforward'],
        'fault_compensation': bool(c['fault_compensation']),
        'delay_compensation': c['delay_compensation'], 'predictor': c['predictor'],
        'command_latency': _f(c['command_latency']), 'control_rate': _f(r['control']),
        'predictor_step': 1.0 / float(r['physics']),
        'max_horizon': _f(n['delay'] + n['jitter'] + 1.0),
        'fault_estimate_source': scn['fault_estimate'],
        'fault_extrapolation': bool(c['fault_extrapolation']),
        'fault_rate_window': _f(c['fault_rate_window']),
        'fault_rate_limit': _f(c['fault_rate_limit']),
        'divergence_threshold': _f(scn['divergence']['tracking_error']),
        'stale_timeout': 3600.0,
    }
    for gain, value in c['gains'].items():
        controller[f"{c['type']}.{gain}"] = _f(value)
    recorder = {'use_sim_time': True, 'output': bag_dir, 'topics': list(RECORDED_TOPICS)}
    if mode == 'wall':
        plant.update({'sim_time': False, 'lockstep': False, 'real_time_factor': 1.0})
        relay.update({'reference_time': 'arrival', 'release_on_clock': False,
                      'jitter': _f(n['jitter']),
                      'drop_probability': _f(n['drop_probability'])})
        for params in (relay, observer, controller, recorder):
            params['use_sim_time'] = False
        controller.update({'lockstep': False, 'time_origin': -1.0, 'stale_timeout': 0.1})
    return {'plant': plant, 'relay': relay, 'fault_observer': observer,
            'ftc_controller': controller, 'recorder': recorder}


def params_file_text(node: str, params: dict) -> str:
    import yaml
    return yaml.safe_dump({node: {'ros__parameters': params}}, sort_keys=False)
