"""The compiled reference loop (ftc_analysis.fastloop) against the interpreted one: the same
runs, to 1e-9 rad (in fact to the bit), over the configurations it runs;
and a clear reason, with the interpreted loop taking over, for those it does not."""
from __future__ import annotations

import numpy as np
import pytest

from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate


def _scenario(duration=6.0, rate=1000.0, source='observer', **sections):
    d = {'name': 'fast_loop', 'duration': duration,
         'rates': {'physics': 1000.0, 'publish': rate, 'control': rate},
         # case 1 moved to switch on at 3 s: a jump the detector reports inside the run
         'plant': {'fault_case': 1, 'fault_time_shift': -27.0},
         'network': {'delay': 0.2},
         'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
         'fault_estimate': source,
         'observer': {'design': 'certified', 'jump_detection': True}}
    for section, values in sections.items():
        d[section] = {**d.get(section, {}), **values}
    return from_dict(d)


CASES = {
    'observer, 1 kHz, incremental': {},
    'observer, 200 Hz, jitter': {'rate': 200.0, 'network': {'jitter': 0.02}},
    'observer, exact predictor': {'controller': {'predictor': 'exact'}},
    'observer, loss and jitter': {'rate': 200.0,
                                  'network': {'jitter': 0.01, 'drop_probability': 0.2}},
    'observer, no jump detection, case 3': {
        'duration': 25.0, 'rate': 200.0, 'observer': {'jump_detection': False},
        'plant': {'fault_case': 3, 'fault_time_shift': -17.0}},
    'observer, no slope': {'controller': {'fault_extrapolation': False}},
    'oracle, PD + comp, case 3': {'source': 'oracle', 'duration': 8.0,
                                  'controller': {'type': 'pd_comp'},
                                  'plant': {'fault_case': 3, 'fault_time_shift': -17.0}},
    'oracle, printed scheme (diverges)': {'source': 'oracle', 'rate': 200.0,
                                          'network': {'delay': 0.5},
                                          'controller': {'delay_compensation': 'none'}},
    'zero estimate, case 2': {'source': 'zero', 'rate': 200.0,
                              'plant': {'fault_case': 2, 'fault_time_shift': -23.0}},
    'observer, short delay, printed feedforward': {
        'network': {'delay': 0.05}, 'controller': {'type': 'pd_comp', 'feedforward': 'printed'}},
    # the real arm apart from the model: payload error and a payload step, friction, sensors
    'observer, the real arm: payload, friction, noisy sensors': {
        'rate': 200.0, 'plant': {
            'arm': {'m1': 1.2, 'm2': 0.8}, 'payload': {'mass': 0.4, 'time': 2.0},
            'friction': {'viscous': [0.5, 0.5], 'coulomb': [1.0, 1.0]},
            'sensors': {'position_resolution': 2 * np.pi / 2 ** 16, 'velocity_noise': 0.01}}},
    # a model holding friction (the law compensates it, the predictor and the observer
    # integrate it) and the detector's window on noisy velocities (its noise floor)
    'observer, a model with friction, windowed jump detection on noise': {
        'rate': 200.0, 'observer': {'jump_window': 10},
        'model': {'friction': {'viscous': [0.4, 0.6], 'coulomb': [0.8, 1.1]}},
        'plant': {'friction': {'viscous': [0.5, 0.5], 'coulomb': [1.0, 1.0]},
                  'sensors': {'position_resolution': 2 * np.pi / 2 ** 16,
                              'velocity_noise': 0.01}}},
    'oracle, a model of other lengths, friction': {
        'source': 'oracle', 'rate': 200.0, 'model': {'arm': {'l1': 0.9, 'm2': 1.1}},
        'plant': {'friction': {'viscous': [0.2, 0.1], 'coulomb': [0.5, 0.3],
                               'coulomb_velocity': 0.05}}},
}


@pytest.mark.parametrize('name', list(CASES))
def test_the_compiled_loop_computes_the_interpreted_loops_run(name):
    kw = dict(CASES[name])
    scn = _scenario(**{k: kw.pop(k) for k in ('duration', 'rate', 'source') if k in kw}, **kw)
    fast = simulate(scn, record_predictions=True, fast=True)
    ref = simulate(scn, record_predictions=True, fast=False)
    assert fast.q.shape == ref.q.shape and len(fast.t) > 100
    for a, b in ((fast.q, ref.q), (fast.dq, ref.dq), (fast.u, ref.u), (fast.f_hat, ref.f_hat),
                 (fast.fault_torque, ref.fault_torque)):
        assert np.max(np.abs(a - b)) <= 1e-9
    assert fast.diverged_at == ref.diverged_at
    for key in ('estimate_t', 'estimate_f', 'predictions', 'commands'):
        a, b = fast.extras[key], ref.extras[key]
        assert a.shape == b.shape and (a.size == 0 or np.max(np.abs(a - b)) <= 1e-9), key
    for key in ('reanchors', 'fault_onset', 'stopped', 'jumps'):
        assert fast.extras[key] == ref.extras[key], key
    assert ('measured' in fast.extras) == ('measured' in ref.extras)
    if 'measured' in ref.extras:  # what /joint_states carried: the sensors' reading
        a, b = fast.extras['measured'], ref.extras['measured']
        assert a.shape == (len(ref.t), 4) and np.max(np.abs(a - b)) <= 1e-9
        assert 0 < np.max(np.abs(b[:, :2] - ref.q)) <= np.pi / 2 ** 16 + 1e-12
    if scn['fault_estimate'] == 'observer':
        assert len(fast.extras['estimate_t']) > 100
    if 'diverges' in name:
        assert fast.diverged_at is not None and fast.extras['stopped'].startswith('safety stop')


def test_the_jump_is_detected_and_tracked_in_the_compiled_loop():
    """Not just equal: the observer's run in the compiled loop reports the step of case 1 at
    3 s and its estimate reaches the 13.5 N m within 0.1 s of the delayed sample."""
    r = simulate(_scenario(), fast=True)
    t, f = r.extras['estimate_t'], r.extras['estimate_f'][:, 0]
    assert r.extras['fault_onset'] == pytest.approx(3.0, abs=0.15)
    after = (t > 3.1) & (t < 3.8)
    assert np.all(np.abs(f[after] - 13.5) < 0.5)


@pytest.mark.slow  # (conftest.py) more than ~5 s of CPU
def test_what_the_compiled_loop_does_not_run_falls_back_with_its_reason():
    scn = _scenario(plant={'disturbance_bound': 0.5})
    with pytest.raises(ValueError, match='disturbance'):
        simulate(scn, fast=True)
    auto, ref = simulate(scn), simulate(scn, fast=False)
    assert np.array_equal(auto.q, ref.q)


def test_a_learned_model_is_refused_by_the_compiled_loop_and_run_by_the_interpreted_one():
    scn = _scenario(duration=1.0, model={'learn': True})
    with pytest.raises(ValueError, match='learned model'):
        simulate(scn, fast=True)
    r = simulate(scn)  # the default path falls back
    assert r.extras['theta'].shape == (len(r.extras['estimate_t']), 9)
