"""The loop that learns the arm (model.learn) against the fixed model, the matched model and
the matched delayed oracle, and the predictor's loss with the true fault.

    python bench/learning.py [--quick]

Fault case 3 (printed), PDSMC + predictor, td = 0.5 s, 200 Hz, on the loop's own certified
observer (ftc-sim runs, which the lockstep graph reproduces to the bit):

- the real arm: m1 -20 %, m2 +30 %, viscous 0.5 N m s/rad and Coulomb 1 N m per joint,
  encoders of 2^16 counts and velocity noise 0.01 rad/s, the observer's noise settings, 100 s:
  RMS from 10 s of the fixed paper model, the learnt one, the matched model (the true arm
  known) and the matched delayed oracle, with the ratios; the learnt parameters' error at 5 s
  and 10 s, under the fault, and the friction's; the jump alarms;
- m2 -20 % alone, 30 s: fixed, learnt and matched;
- the real arm learnt, a payload of +50 % on m2 taken at 40 s and case 3's jump at 50 s: the
  steps told apart (fault_observer.model_change); with --long S, S s of it with no fault:
  its alarms, diagnoses and |f_hat|;
- with the exact model and the true fault, td = 0.5 s against td = 0 (RMS from 5 s), for both
  predictors (docs/fault_tolerance.md). --quick: the first part only.
The learning runs in the interpreted loop: about a minute on this machine.
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from ftc_analysis.scenario import from_dict, true_theta
from ftc_analysis.sim import simulate

NOISE = {'position_resolution': 2 * math.pi / 2 ** 16, 'velocity_noise': 0.01}
FRICTION = {'viscous': [0.5, 0.5], 'coulomb': [1.0, 1.0]}
# the observer's settings for noisy velocities (docs/real_arm.md)
NOISY = {'jump_window': 10, 'certified_alpha': 5.0, 'certified_bandwidth': 20.0}


def scenario(duration: float, plant: dict, model: dict | None = None, learn: bool = False,
             observer: dict | None = None, source: str = 'observer', td: float = 0.5,
             **controller) -> dict:
    return {'name': 'learning', 'duration': duration,
            'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
            'plant': {'fault_case': 3, 'fault_case3_form': 'printed', **plant},
            'network': {'delay': td}, 'fault_estimate': source,
            'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor', **controller},
            'observer': {'design': 'certified', 'jump_detection': True, **(observer or {})},
            'model': {**(model or {}), 'learn': learn}}


def rms(run, since: float) -> np.ndarray:
    late = run.t >= since
    return np.sqrt(np.mean((run.q_des - run.q)[late] ** 2, axis=0))


def row(label: str, run, since: float = 10.0) -> np.ndarray | None:
    if run.diverged_at is not None:
        print(f'{label:36s} diverged at {run.diverged_at:.2f} s', flush=True)
        return None
    r = rms(run, since)
    print(f'{label:36s} RMS from {since:g} s {r[0]:.4f} / {r[1]:.4f} rad', flush=True)
    return r


def real_arm() -> None:
    plant = {'arm': {'m1': 0.8, 'm2': 1.3}, 'friction': FRICTION, 'sensors': NOISE}
    true_model = {'arm': {'m1': 0.8, 'm2': 1.3}, 'friction': FRICTION}
    window = NOISY
    print('the real arm (m1 -20 %, m2 +30 %, friction, noisy sensors), 100 s:')
    row('fixed paper model', simulate(from_dict(scenario(100.0, plant, observer=window))))
    learnt_scn = from_dict(scenario(100.0, plant, learn=True, observer=window))
    learnt = simulate(learnt_scn)
    a = row('learnt', learnt)
    b = row('matched model', simulate(from_dict(scenario(100.0, plant, model=true_model,
                                                         observer=window))))
    c = row('matched model, delayed oracle', simulate(from_dict(
        scenario(100.0, plant, model=true_model, source='delayed_oracle'))))
    if a is not None and b is not None and c is not None:
        print(f'   learnt / matched {a[0] / b[0]:.3f} / {a[1] / b[1]:.3f}x, learnt / matched '
              f'delayed oracle {a[0] / c[0]:.3f} / {a[1] / c[1]:.3f}x')
        print(f'figure: the real arm learnt: RMS {a[0] / b[0]:.3f} / {a[1] / b[1]:.3f}x the '
              f'matched model\'s, {a[0] / c[0]:.3f} / {a[1] / c[1]:.3f}x the matched delayed '
              "oracle's")
    t, theta = learnt.extras['estimate_t'], learnt.extras['theta']
    truth = true_theta(learnt_scn, t)
    rel = np.max(np.abs(theta[:, :5] - truth[:, :5]) / truth[:, :5], axis=1)
    at = {s: rel[min(np.searchsorted(t, s), len(t) - 1)] for s in (5.0, 10.0)}
    friction = np.abs(theta[:, 5:] - truth[:, 5:])[min(np.searchsorted(t, 10.0), len(t) - 1)]
    print(f'   inertial parameters: {100 * at[5.0]:.2f} % off at 5 s, {100 * at[10.0]:.2f} % at '
          f'10 s, at most {100 * rel[t >= 20.0].max():.2f} % under the fault (from 20 s); '
          f'friction at 10 s within {friction.max():.3f}; jump alarms '
          f"{learnt.extras['jumps']}")


def payload_error() -> None:
    print('m2 -20 %, 30 s:')
    plant = {'arm': {'m2': 0.8}}
    row('fixed paper model', simulate(from_dict(scenario(30.0, plant))))
    a = row('learnt', simulate(from_dict(scenario(30.0, plant, learn=True))))
    b = row('matched model', simulate(from_dict(scenario(30.0, plant,
                                                         model={'arm': {'m2': 0.8}}))))
    if a is not None and b is not None:
        print(f'   learnt / matched {a[0] / b[0]:.3f} / {a[1] / b[1]:.3f}x')


def payload_step(long_run: float) -> None:
    """The real arm learnt; a payload of +50 % on m2 taken at 40 s, case 3's 18 N m jump at
    50 s: what the observer's step test reported (fault_observer.model_change); with
    long_run > 0, that many seconds of the same arm with no fault and no payload: its
    alarms and diagnoses, and |f_hat| once learnt."""
    plant = {'arm': {'m1': 0.8, 'm2': 1.3}, 'friction': FRICTION, 'sensors': NOISE,
             'payload': {'mass': 0.65, 'time': 40.0}}
    window = NOISY
    print('the real arm learnt, +0.65 kg (+50 %) on m2 at 40 s, case 3 (18 N m jump at 50 s), '
          '60 s:')
    scn = from_dict(scenario(60.0, plant, learn=True, observer=window))
    run = simulate(scn)
    row('learnt', run)
    for d in run.extras['diagnoses']:
        size = (f"payload {d['size'][0]:+.3f} kg on m2" if d['kind'] == 'model' else
                f"fault step {d['size'][0]:+.2f} N m")
        print(f"   {d['kind']:6s} seen at {d['onset']:.3f} s, told at {d['decided']:.3f} s: "
              f"{size} (RSS ratio {d['rss_ratio']:.3g})")
    t, theta = run.extras['estimate_t'], run.extras['theta']
    truth = true_theta(scn, t)
    rel = np.max(np.abs(theta[:, :5] - truth[:, :5]) / truth[:, :5], axis=1)
    print(f"   jump alarms {run.extras['jumps']}; the inertial parameters against the loaded "
          f'arm at most {100 * rel[(t > 42.0) & (t < 50.0)].max():.2f} % off over (42, 50) s')
    if long_run <= 0.0:
        return
    quiet = {**plant, 'fault_case': 0, 'payload': {'mass': 0.0, 'time': 0.0}}
    print(f'the same arm, no fault and no payload, {long_run:g} s:')
    run = simulate(from_dict(scenario(long_run, quiet, learn=True, observer=window)))
    row('learnt', run)
    t, f = run.extras['estimate_t'], np.abs(run.extras['estimate_f'][:, 0])
    late = t >= 10.0
    print(f"   jump alarms {run.extras['jumps']}, diagnoses {len(run.extras['diagnoses'])}; "
          f'|f_hat| from 10 s: 99th percentile {np.percentile(f[late], 99):.3f}, max '
          f'{f[late].max():.3f} N m, above 0.2 N m in {np.sum(f[late] > 0.2)} of '
          f'{np.sum(late)} estimates')


def predictor_loss() -> None:
    print('the exact model and the true fault: td = 0.5 s against td = 0, RMS from 5 s:')
    for predictor in ('incremental', 'exact'):
        runs = [simulate(from_dict(scenario(100.0, {}, source='oracle', td=td,
                                            predictor=predictor))) for td in (0.0, 0.5)]
        r0, r5 = rms(runs[0], 5.0), rms(runs[1], 5.0)
        print(f'   {predictor:12s} {r5[0] / r0[0]:.2f}x / {r5[1] / r0[1]:.2f}x '
              f'({r5[0]:.5f} / {r5[1]:.5f} against {r0[0]:.5f} / {r0[1]:.5f} rad)')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true')
    ap.add_argument('--long', type=float, default=0.0, metavar='S',
                    help='also S s with no fault, for its alarms and |f_hat| (1000: ~5 min)')
    args = ap.parse_args()
    real_arm()
    if not args.quick:
        payload_error()
        payload_step(args.long)
        predictor_loss()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
