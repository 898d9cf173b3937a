"""A scenario (ftc_analysis.scenario) as the ROS graph runs it: one parameter set per node,
in the `node_name: ros__parameters:` form of a --params-file. Pure.

The graph runs in lockstep sim time (the plant waits for the controller's answer at every
sample), so the result is a function of the scenario only: the same numbers on a fast or a
slow machine, and those of `ftc-sim` on the same scenario.
"""
from __future__ import annotations

from ftc_analysis.components import component_parameters
from ftc_common.command_grid import WALL_CLOCK_TRANSIT
from manip_plant.params import SPEC as PLANT_SPEC
from ftc_analysis.scenario import Scenario, ScenarioError

# What every bag of a run holds (the analysis reads these). Left out, as derived copies that
# cost the recorder a quarter of its CPU: /clock (the sample stamps) and
# /ftc_controller/commands (the same numbers as command_stamped).
RECORDED_TOPICS = (
    '/joint_states', '/joint_states_delayed', '/plant/true_fault', '/plant/true_disturbance',
    '/fault_observer/fault_estimate', '/ftc_controller/command_stamped',
    '/diagnostics', '/plant/true_joint_states',  # (only when the sensors are not exact)
    '/fault_observer/model',  # (only when the observer learns the arm: model.learn)
    '/fault_observer/diagnosis',  # (the same)
)
# the recorder takes these types only (a stray publisher of another type is not recorded)
TOPIC_TYPES = {t: 'diagnostic_msgs/msg/DiagnosticArray'
               if t in ('/diagnostics', '/fault_observer/diagnosis')
               else 'sensor_msgs/msg/JointState' for t in RECORDED_TOPICS}
NODES = (  # (package, executable, node name)
    ('manip_plant', 'plant_node', 'plant'),
    ('netdelay_relay', 'relay_node', 'relay'),
    ('fault_observer', 'observer_node', 'fault_observer'),
    ('ftc_controller', 'controller_node', 'ftc_controller'),
    ('ftc_bringup', 'recorder_node', 'recorder'),
)
#: the nice value `ftc-run --wall-clock` gives the nodes on the control path (control_path): on
#: two cores shared with the recorder they then take a core first when one frees, as a
#: control loop's threads get a real-time priority on a robot (bench/graph.py: instants
#: answered at 500 Hz 85 % -> 98-99 % with it, measured in one session)
CONTROL_PATH_NICE = -10


def control_path(scn) -> tuple[str, ...]:
    """The nodes a command waits for: plant, relay, controller, and the observer when the
    controller compensates its estimate (not the recorder, nor a live view)."""
    return ('plant', 'relay', 'ftc_controller') + (
        ('fault_observer',) if scn['fault_estimate'] == 'observer' else ())


# beside a run with ftc-run --live: passive, never a lockstep participant (ftc_bringup.live_view)
LIVE_VIEW = ('ftc_bringup', 'live_view', 'live_view')

def check_lockstep(scn: Scenario) -> None:
    r, n = scn['rates'], scn['network']
    if r['publish'] != r['control']:
        raise ScenarioError('the ROS graph runs one control tick per sample: rates.publish '
                            f"({r['publish']:g}) must equal rates.control ({r['control']:g})")
    if n['jitter'] != 0.0 or n['drop_probability'] != 0.0:
        raise ScenarioError('lockstep runs need network.jitter = 0 and drop_probability = 0 '
                            '(the controller awaits the sample stamped t - td at each tick)')


MODES = ('lockstep', 'wall')


def recorded_topics(scn: Scenario) -> list[str]:
    """The topics of RECORDED_TOPICS the run publishes (the recorder in lockstep waits for
    each of them before it joins)."""
    p = scn['plant']
    published = {'/plant/true_disturbance': p['disturbance_bound'] > 0.0,
                 '/plant/true_joint_states': any(v > 0.0 for v in p['sensors'].values()),
                 '/fault_observer/model': scn['model']['learn'],
                 '/fault_observer/diagnosis': scn['model']['learn']}
    return [t for t in RECORDED_TOPICS if published.get(t, True)]


def node_parameters(scn: Scenario, bag_dir: str, mode: str = 'lockstep',
                    live_port: int | None = None) -> dict[str, dict]:
    """{node name: parameters} for the five nodes of a run of `scn`: the components'
    parameters (ftc_analysis.components) plus the clock and lockstep wiring of `mode`.

    mode 'lockstep': sim time, deterministic (see the module docstring); every node but the
    plant is a participant of its lockstep (ftc_common.lockstep). 'wall': every node on the
    wall clock at the scenario's rates, as on a real network; the numbers then depend on the
    machine (what bench/graph.py measures). `live_port`: add the live view on that port."""
    if mode not in MODES:
        raise ScenarioError(f'mode must be one of {MODES}, got {mode!r}')
    if mode == 'lockstep':
        check_lockstep(scn)
    elif scn['rates']['publish'] != scn['rates']['control']:
        raise ScenarioError('rates.publish must equal rates.control')
    params = component_parameters(scn)
    topics = recorded_topics(scn)
    params['recorder'] = {'output': bag_dir, 'topics': topics,
                          'topic_types': [f'{t}={TOPIC_TYPES[t]}' for t in topics]}
    lock = mode == 'lockstep'
    params['plant'].update({
        'use_sim_time': False, 'sim_time': lock, 'real_time_factor': 0.0 if lock else 1.0,
        'lockstep': lock, 'lockstep_participants': [n for _, _, n in NODES if n != 'plant']})
    if not lock:
        # on the wall clock a dead controller must not leave its last torque applied: the
        # plant's own default timeout (its timeout policy holds the arm until commands come)
        params['plant']['command_timeout'] = PLANT_SPEC['command_timeout'].default
        # and the trajectory starts when the controller is there (its start takes seconds);
        # meanwhile, and whenever commands stop, the arm is held where it is (a fault would
        # push it away from a gravity-and-damping policy at up to |N f| / damping rad/s)
        params['plant'].update({'wait_for_controller': True, 'timeout_policy': 'hold_position',
                                'timeout_stiffness': 100.0, 'timeout_damping': 20.0})
        if scn['plant']['timed_commands']:
            # each stamped command acts at the instant its tick predicted, with a transit
            # that covers the tick's compute and the hop (ftc_common.command_grid)
            params['plant'].update({'timed_commands': True,
                                    'command_transit': WALL_CLOCK_TRANSIT})
            params['ftc_controller'].update({'command_transit': WALL_CLOCK_TRANSIT,
                                             'timed_commands': True})
    # in lockstep only the controller reads /clock (to tell a stalled relay, ftc_common.lockstep):
    # the relay, the observer and the recorder take their time from the samples' stamps, one
    # message less each a cycle (/clock to four readers was 40 % of the floor's CPU a cycle:
    # bench/lockstep.py --floor-variants)
    params['relay'].update({
        'use_sim_time': False, 'input_topic': '/joint_states',
        'output_topic': '/joint_states_delayed', 'message_type': 'sensor_msgs/msg/JointState',
        'reference_time': 'header_stamp' if lock else 'arrival', 'lockstep': lock})
    params['fault_observer'].update({'use_sim_time': False, 'lockstep': lock})
    params['ftc_controller'].update({
        'use_sim_time': lock, 'lockstep': lock, 'time_origin': 0.0 if lock else -1.0,
        'divergence_grace': 0.0 if lock else 2.0, 'rejoin_time': 0.0 if lock else 2.0,
        # lockstep: a tick waits for its sample, which is never stale
        'stale_timeout': 3600.0 if lock else 0.1})
    params['recorder'].update({'use_sim_time': False, 'lockstep_join': lock,
                               'clock_topic': '/joint_states' if lock else ''})
    if live_port is not None:
        ctl = params['ftc_controller']
        params['live_view'] = {
            'port': live_port, 'sim_time': lock, 'robot': 'two_link',
            'robot_link_lengths': [params['plant']['l1'], params['plant']['l2']],
            'robot_joint_names': list(params['plant']['joint_names']),
            'trajectory_amplitude': list(ctl['trajectory_amplitude']),
            'trajectory_omega': list(ctl['trajectory_omega'])}
    return params


def params_file_text(node: str, params: dict) -> str:
    import yaml
    return yaml.safe_dump({node: {'ros__parameters': params}}, sort_keys=False)
