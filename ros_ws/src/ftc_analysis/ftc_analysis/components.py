"""A scenario as the parameters of its four components, resolved against their specs
(manip_plant.params, netdelay_relay.params, fault_observer.params, ftc_controller.params).

The one mapping from scenario keys to component parameters: ftc-sim builds its runtimes from
it and the ROS runner (ftc_bringup.system) writes it into the nodes' params files, so the
reference simulation and the graph cannot be configured apart. Pure.
"""
from __future__ import annotations

from fault_observer.params import SCENARIO_KEYS, SPEC as OBSERVER_SPEC
from ftc_common.paramspec import ParamError
from ftc_controller.params import SPEC as CONTROLLER_SPEC
from manip_plant.params import SPEC as PLANT_SPEC
from netdelay_relay.params import SPEC as RELAY_SPEC

from .scenario import Scenario, ScenarioError

# A diverging arm is stopped by the plant itself well before its numbers overflow.
SAFETY_VELOCITY_LIMIT = 100.0  # rad/s
COMPONENTS = ('plant', 'relay', 'fault_observer', 'ftc_controller')


def _f(x) -> float | list:
    return [float(v) for v in x] if isinstance(x, (list, tuple)) else float(x)


def component_parameters(scn: Scenario) -> dict[str, dict]:
    """{component: resolved parameters} of a run of `scn` (clock and lockstep settings are
    the runner's business, not the scenario's)."""
    r, p, n, c = scn['rates'], scn['plant'], scn['network'], scn['controller']
    plant = {
        'physics_rate': _f(r['physics']), 'publish_rate': _f(r['publish']),
        'truth_rate': _f(r['publish']), 'duration': _f(scn['duration']),
        'fault_case': int(p['fault_case']), 'fault_case3_form': p['fault_case3_form'],
        'fault_scale': _f(p['fault_scale']), 'fault_time_shift': _f(p['fault_time_shift']),
        'initial_position': _f(p['initial_position']),
        'initial_velocity': _f(p['initial_velocity']),
        'disturbance_bound': _f(p['disturbance_bound']), 'disturbance_seed': int(scn['seed']),
        'effort_limit': _f(p['effort_limit']),
        **{k: _f(v) for k, v in p['arm'].items()},
        'viscous_friction': _f(p['friction']['viscous']),
        'coulomb_friction': _f(p['friction']['coulomb']),
        'coulomb_velocity': _f(p['friction']['coulomb_velocity']),
        'payload_mass': _f(p['payload']['mass']), 'payload_time': _f(p['payload']['time']),
        'position_resolution': _f(p['sensors']['position_resolution']),
        'velocity_noise': _f(p['sensors']['velocity_noise']), 'sensor_seed': int(scn['seed']),
        # commands switch the torque on the control grid only (as in the lockstep round):
        # what the observer's input model and the controller's act_time assume
        'command_rate': _f(r['control']) if p['command_grid'] else 0.0,
        # as the reference loop: no timeout policy before the first command (t < td)
        'command_timeout': 1e9,
        'safety_velocity_limit': SAFETY_VELOCITY_LIMIT,
    }
    relay = {
        'delay': _f(n['delay']), 'jitter': _f(n['jitter']),
        'drop_probability': _f(n['drop_probability']), 'seed': int(scn['seed']),
        'expected_rate': _f(r['publish']),
    }
    # a design's own parameters as `observer: {DESIGN: {NAME: value}}` (or `DESIGN.NAME`)
    o = {}
    for k, v in scn['observer'].items():
        o.update({f'{k}.{kk}': vv for kk, vv in v.items()} if isinstance(v, dict) else {k: v})
    unknown = set(o) - set(SCENARIO_KEYS) - set(OBSERVER_SPEC.defaults())
    if unknown:
        raise ScenarioError(f'unknown observer keys {sorted(unknown)}')
    observer = {}
    for k, v in o.items():
        name = SCENARIO_KEYS.get(k, k)
        default = OBSERVER_SPEC[name].default
        observer[name] = (str(v) if isinstance(default, str) else
                          float(v) if isinstance(default, float) and not isinstance(v, bool)
                          else v)
    observer.setdefault('input_step', 1.0 / float(r['physics']))
    # the arm the controller, its predictor and the observer hold; learned online, by the
    # observer, with model.learn
    mf = scn['model']['friction']
    model = {**{f'model_{k}': _f(v) for k, v in scn['model']['arm'].items()},
             'model_viscous_friction': _f(mf['viscous']),
             'model_coulomb_friction': _f(mf['coulomb']),
             'model_coulomb_velocity': _f(mf['coulomb_velocity'])}
    observer.update(model)
    learn = scn['model']['learn']
    observer['learn_model'] = learn
    for k, v in scn['model']['identification'].items():
        name = f'identification.{k}'
        if name not in OBSERVER_SPEC.defaults():
            raise ScenarioError(f'unknown key model.identification.{k}')
        observer[name] = _f(v)
    controller = {
        'controller': c['type'], 'feedforward': c['feedforward'],
        'fault_compensation': bool(c['fault_compensation']),
        'delay_compensation': c['delay_compensation'], 'predictor': c['predictor'],
        'command_latency': _f(c['command_latency']), 'control_rate': _f(r['control']),
        'command_grid': bool(p['command_grid']),
        'predictor_step': 1.0 / float(r['physics']),
        'max_horizon': _f(n['delay'] + n['jitter'] + 1.0),
        'fault_estimate_source': scn['fault_estimate'],
        'fault_extrapolation': bool(c['fault_extrapolation']),
        'fault_rate_window': _f(c['fault_rate_window']),
        'fault_rate_limit': _f(c['fault_rate_limit']),
        'divergence_threshold': _f(scn['divergence']['tracking_error']),
        'effort_limit': _f(p['effort_limit']),
        'model_source': 'observer' if learn else 'parameters',
        **model,
    }
    for gain, value in c['gains'].items():
        controller[f"{c['type']}.{gain}"] = _f(value)
    try:
        return {'plant': PLANT_SPEC.resolve(plant), 'relay': RELAY_SPEC.resolve(relay),
                'fault_observer': OBSERVER_SPEC.resolve(observer),
                'ftc_controller': CONTROLLER_SPEC.resolve(controller)}
    except ParamError as exc:
        raise ScenarioError(str(exc)) from exc
