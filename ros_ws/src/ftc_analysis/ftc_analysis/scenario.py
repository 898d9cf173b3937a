"""Scenario files: one YAML describing an experiment, read by ftc-sim and the ROS runner alike.

    name: case3_pdsmc_predictor
    duration: 100.0            # s of plant time
    seed: 0
    rates: {physics: 1000.0, publish: 1000.0, control: 1000.0}   # Hz
    plant: {fault_case: 3, fault_case3_form: printed, fault_scale: 1.0,
            fault_time_shift: 0.0, initial_position: [0, 0], initial_velocity: [0, 0],
            disturbance_bound: 0.0, effort_limit: 300.0,
            command_grid: true,   # commands act on the control grid only (false: on arrival)
            timed_commands: false,  # wall clock: each at the instant its tick predicted
            arm: {l1: 1.0, l2: 0.8, m1: 1.0, m2: 1.0},   # the true arm (m, kg)
            friction: {viscous: [0, 0], coulomb: [0, 0],   # N m s/rad, N m per joint,
                       coulomb_velocity: 0.01},            # c tanh(dq / coulomb_velocity)
            payload: {mass: 0.0, time: 0.0},   # kg added to m2 from time [s] on
            sensors: {position_resolution: 0.0,   # rad, encoder quantization (0: exact)
                      velocity_noise: 0.0}}       # rad/s, std of white velocity noise
    model: {arm: {l1: 1.0, l2: 0.8, m1: 1.0, m2: 1.0},   # the arm the controller, predictor
                                                         # and observer hold
           friction: {viscous: [0, 0], coulomb: [0, 0], coulomb_velocity: 0.01},  # (none)
           learn: false,         # identify the arm online and feed it to all three
           identification: {}}   # its settings (fault_observer identification.*)
    network: {delay: 0.5, jitter: 0.0, drop_probability: 0.0}
    controller: {type: pdsmc, feedforward: corrected, fault_compensation: true,
                 delay_compensation: predictor, predictor: incremental,
                 command_latency: 0.001, gains: {KP: [20, 30], ...},
                 fault_extrapolation: true,   # observer: carry f_hat across td by its slope
                 fault_rate_window: 0.5, fault_rate_limit: 5.0}   # s, (N m)/s
    fault_estimate: oracle     # oracle (the plant's true fault) | zero | observer
    divergence: {tracking_error: 10.0}   # rad; beyond it the run is stopped as diverged

Every key is optional (the paper's defaults); an unknown key is an error.
"""
from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import yaml

from ftc_controller.laws import FEEDFORWARDS
from ftc_controller.registry import CONTROLLERS
from ftc_controller.params import DELAY_COMPENSATIONS, FAULT_SOURCES as FAULT_ESTIMATES
from ftc_controller.predictor import PREDICTORS
from manip_model import TwoLinkArm
from manip_plant.faults import CASE3_FORMS


#: plant.arm and model.arm: the paper's arm (manip_model.TwoLinkArm) [m, kg]
ARM_DEFAULTS = {k: getattr(TwoLinkArm(), k) for k in ('l1', 'l2', 'm1', 'm2')}

DEFAULTS: dict[str, Any] = {
    'name': 'scenario',
    'duration': 100.0,
    'seed': 0,
    'rates': {'physics': 1000.0, 'publish': 1000.0, 'control': 1000.0},
    'plant': {'fault_case': 3, 'fault_case3_form': 'printed', 'fault_scale': 1.0,
              'fault_time_shift': 0.0, 'initial_position': [0.0, 0.0],
              'initial_velocity': [0.0, 0.0], 'disturbance_bound': 0.0,
              'effort_limit': 300.0, 'command_grid': True, 'timed_commands': False,
              'arm': dict(ARM_DEFAULTS),
              'friction': {'viscous': [0.0, 0.0], 'coulomb': [0.0, 0.0],
                           'coulomb_velocity': TwoLinkArm().coulomb_velocity},
              'payload': {'mass': 0.0, 'time': 0.0},
              'sensors': {'position_resolution': 0.0, 'velocity_noise': 0.0}},
    'model': {'arm': dict(ARM_DEFAULTS),
              'friction': {'viscous': [0.0, 0.0], 'coulomb': [0.0, 0.0],
                           'coulomb_velocity': TwoLinkArm().coulomb_velocity},
              'learn': False, 'identification': {}},
    'network': {'delay': 0.5, 'jitter': 0.0, 'drop_probability': 0.0},
    'controller': {'type': 'pdsmc', 'feedforward': 'corrected', 'fault_compensation': True,
                   'delay_compensation': 'predictor', 'predictor': 'incremental',
                   'command_latency': 0.001, 'gains': {}, 'fault_extrapolation': True,
                   'fault_rate_window': 0.5, 'fault_rate_limit': 5.0},
    'fault_estimate': 'oracle',
    'observer': {},
    'divergence': {'tracking_error': 10.0},
}


# mappings whose keys are the components' parameters, not the scenario's own
OPEN_MAPPINGS = {('observer',), ('controller', 'gains'), ('model', 'identification')}


class ScenarioError(ValueError):
    """A scenario file that cannot be run, with the reason."""


def _merge(base: dict, over: dict, path: str) -> dict:
    out = copy.deepcopy(base)
    for key, value in over.items():
        if key not in base:
            raise ScenarioError(f'unknown key {path}{key}')
        if isinstance(base[key], dict) and tuple(f'{path}{key}'.split('.')) not in OPEN_MAPPINGS:
            if not isinstance(value, dict):
                raise ScenarioError(f'{path}{key} must be a mapping')
            out[key] = _merge(base[key], value, f'{path}{key}.')
        else:
            out[key] = value
    return out


@dataclass(frozen=True)
class Scenario:
    data: dict

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    @property
    def name(self) -> str:
        return self.data['name']

    def with_changes(self, **changes) -> 'Scenario':
        """A copy with dotted keys replaced, e.g. with_changes(**{'network.delay': 0.2}).
        Under the open mappings (`observer`, `controller.gains`) a key the base does not
        hold is added, as the file could have held it (`observer.DESIGN.NAME` too, a
        design's own parameter); the observer's or the controller's parameter spec then
        says whether it is one."""
        data = copy.deepcopy(self.data)
        for dotted, value in changes.items():
            node = data
            *parents, last = dotted.split('.')
            for i, p in enumerate(parents):
                if isinstance(node, dict) and p not in node \
                        and tuple(parents[:i]) == ('observer',):
                    node[p] = {}  # a design's own parameters: observer.DESIGN.NAME
                if not isinstance(node, dict) or p not in node:
                    raise ScenarioError(f'unknown key {dotted}')
                node = node[p]
            open_mapping = tuple(parents) in OPEN_MAPPINGS or parents[:1] == ['observer']
            if not isinstance(node, dict) or (last not in node and not open_mapping):
                raise ScenarioError(f'unknown key {dotted}')
            node[last] = value
        return from_dict(data)


def true_theta(scn: Scenario, t) -> np.ndarray:
    """(len(t), 9): the true arm's base parameters (manip_model.identification) at the
    plant times t [s]: plant.arm with its friction, the payload from its time on."""
    from manip_model.identification import base_parameters
    p = scn['plant']
    arm = TwoLinkArm(**p['arm'], viscous=tuple(p['friction']['viscous']),
                     coulomb=tuple(p['friction']['coulomb']))
    t = np.asarray(t, float)
    out = np.tile(base_parameters(arm), (len(t), 1))
    if p['payload']['mass'] != 0.0:
        loaded = TwoLinkArm(**{**p['arm'], 'm2': p['arm']['m2'] + p['payload']['mass']},
                            viscous=arm.viscous, coulomb=arm.coulomb)
        out[t >= p['payload']['time']] = base_parameters(loaded)
    return out


def model_theta(scn: Scenario) -> np.ndarray:
    """(9,): the base parameters of the model the components hold (model.arm,
    model.friction), where a learning loop starts."""
    from manip_model.identification import base_parameters
    m = scn['model']
    return base_parameters(TwoLinkArm(**m['arm'], viscous=tuple(m['friction']['viscous']),
                                      coulomb=tuple(m['friction']['coulomb'])))


def from_dict(raw: dict | None) -> Scenario:
    data = _merge(DEFAULTS, raw or {}, '')
    _validate(data)
    return Scenario(data)


def load(path: str) -> Scenario:
    try:
        with open(path) as f:
            raw = yaml.safe_load(f)
    except OSError as exc:
        raise ScenarioError(f'cannot read {path}: {exc.strerror}') from exc
    except yaml.YAMLError as exc:
        raise ScenarioError(f'{path} is not valid YAML: {exc}') from exc
    if raw is not None and not isinstance(raw, dict):
        raise ScenarioError(f'{path}: a scenario is a mapping')
    return from_dict(raw)


def _positive(value, name: str) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ScenarioError(f'{name} must be a positive number, got {value!r}')


def _non_negative(value) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value) and value >= 0


def _validate(d: dict) -> None:
    _positive(d['duration'], 'duration')
    for k in ('physics', 'publish', 'control'):
        _positive(d['rates'][k], f'rates.{k}')
    for k in ('publish', 'control'):
        ratio = d['rates']['physics'] / d['rates'][k]
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ScenarioError(f'rates.{k} must divide rates.physics')
    p = d['plant']
    if p['fault_case'] not in (0, 1, 2, 3):
        raise ScenarioError('plant.fault_case must be 0, 1, 2 or 3')
    if p['fault_case3_form'] not in CASE3_FORMS:
        raise ScenarioError(f'plant.fault_case3_form must be one of {CASE3_FORMS}')
    for key in ('command_grid', 'timed_commands'):
        if not isinstance(p[key], bool):
            raise ScenarioError(f'plant.{key} must be true or false')
    if p['timed_commands'] and not p['command_grid']:
        raise ScenarioError('plant.timed_commands needs plant.command_grid: true')
    if p['timed_commands'] and d['controller']['command_latency'] != 1.0 / d['rates']['physics']:
        # the plant's command instants are one physics step after the grid's: the controller
        # must predict to the same ones
        raise ScenarioError('plant.timed_commands needs controller.command_latency = one '
                            'physics step (1 / rates.physics)')
    for where in ('plant.arm', 'model.arm'):
        section, _ = where.split('.')
        for k, v in d[section]['arm'].items():
            _positive(v, f'{where}.{k}')
    if not isinstance(d['model']['learn'], bool):
        raise ScenarioError('model.learn must be true or false')
    if d['model']['learn'] and d['fault_estimate'] != 'observer':
        raise ScenarioError('model.learn needs fault_estimate: observer (the observer '
                            'identifies the arm)')
    for section in ('plant', 'model'):
        fr = d[section]['friction']
        for k in ('viscous', 'coulomb'):
            v = fr[k]
            if not (isinstance(v, (list, tuple)) and len(v) == 2
                    and all(_non_negative(x) for x in v)):
                raise ScenarioError(f'{section}.friction.{k} must be two numbers >= 0 (one '
                                    f'per joint), got {v!r}')
        _positive(fr['coulomb_velocity'], f'{section}.friction.coulomb_velocity')
    pl = p['payload']
    if not (isinstance(pl['mass'], (int, float)) and math.isfinite(pl['mass'])
            and p['arm']['m2'] + pl['mass'] > 0):
        raise ScenarioError(f"plant.payload.mass must keep m2 + mass > 0 (m2 = "
                            f"{p['arm']['m2']!r}), got {pl['mass']!r}")
    if not _non_negative(pl['time']):
        raise ScenarioError(f"plant.payload.time must be a number >= 0, got {pl['time']!r}")
    for k, v in p['sensors'].items():
        if not _non_negative(v):
            raise ScenarioError(f'plant.sensors.{k} must be a number >= 0, got {v!r}')
    n = d['network']
    if not (0.0 <= n['delay'] and 0.0 <= n['jitter'] <= n['delay']
            and 0.0 <= n['drop_probability'] <= 1.0):
        raise ScenarioError('network: need delay >= 0, 0 <= jitter <= delay, '
                            '0 <= drop_probability <= 1')
    c = d['controller']
    if c['type'] not in CONTROLLERS:
        raise ScenarioError(f'controller.type must be one of {CONTROLLERS}')
    if c['feedforward'] not in FEEDFORWARDS:
        raise ScenarioError(f'controller.feedforward must be one of {FEEDFORWARDS}')
    if c['delay_compensation'] not in DELAY_COMPENSATIONS:
        raise ScenarioError(f'controller.delay_compensation must be one of '
                            f'{DELAY_COMPENSATIONS}')
    if c['predictor'] not in PREDICTORS:
        raise ScenarioError(f'controller.predictor must be one of {PREDICTORS}')
    if d['fault_estimate'] not in FAULT_ESTIMATES:
        raise ScenarioError(f'fault_estimate must be one of {FAULT_ESTIMATES}')
    _positive(d['divergence']['tracking_error'], 'divergence.tracking_error')
