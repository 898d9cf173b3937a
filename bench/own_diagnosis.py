"""Fault tolerance on the loop's own diagnosis against the information limit.

    python bench/own_diagnosis.py [--quick]

Runs the reference simulation (which the lockstep graph reproduces to the bit) of fault case 3
(printed), td = 0.5 s with the predictor, 200 Hz, 100 s, for PDSMC and PD + comp compensating
the certified observer's estimate, the delayed oracle, the true fault, and (PDSMC) the
certified observer without jump detection and the paper's observer; prints the tracking RMS
and, per fault jump, the peak deviation and the time to re-converge below 0.05 rad, with the
ratios to the delayed oracle. Then the estimation figures in the same closed loop: step
(case 1), slow sine (case 2), no fault. --quick: PDSMC rows only.
"""
from __future__ import annotations

import argparse

import numpy as np

from ftc_analysis.metrics import fault_jumps, jump_recovery, tracking_metrics
from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate

CERTIFIED = {'design': 'certified', 'jump_detection': True}


def scenario(law: str, source: str, observer: dict | None = None, case: int = 3) -> dict:
    return {'name': f'{law}-{source}', 'duration': 100.0,
            'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
            'plant': {'fault_case': case, 'fault_case3_form': 'printed'},
            'network': {'delay': 0.5}, 'fault_estimate': source,
            'observer': observer if observer is not None else CERTIFIED,
            'controller': {'type': law, 'feedforward': 'corrected',
                           'delay_compensation': 'predictor'}}


def loop_row(label: str, scn: dict) -> dict:
    r = simulate(from_dict(scn))
    jumps = jump_recovery(r.t, r.q, r.q_des, fault_jumps(r.t, r.fault_torque[:, 0]))
    rms = tracking_metrics(r.t, r.q, r.q_des)['rms_error']
    print(f"{label:44s} diverged {r.diverged_at}  RMS {rms[0]:.4f} / {rms[1]:.4f}  " + '  '.join(
        f"jump {j['t']:.0f} s: peak {j['peak_rad']:.3f} rad, re-converged "
        f"{'-' if j['reconverged_s'] is None else format(j['reconverged_s'], '.2f')} s"
        for j in jumps), flush=True)
    return {'rms': rms, 'jumps': jumps}


def ratios(own: dict, ref: dict) -> str:
    peaks = [a['peak_rad'] / b['peak_rad'] for a, b in zip(own['jumps'], ref['jumps'])]
    rms = [a / b for a, b in zip(own['rms'], ref['rms'])]
    return (f"   / delayed oracle: peaks {' / '.join(f'{p:.3f}' for p in peaks)}x, "
            f"RMS {' / '.join(f'{x:.3f}' for x in rms)}x")


def estimation(case: int) -> None:
    r = simulate(from_dict(scenario('pdsmc', 'observer', case=case)))
    te, fe = r.extras['estimate_t'], r.extras['estimate_f'][:, 0]
    err = np.abs(fe - np.interp(te, r.t, r.fault_torque[:, 0]))
    if case == 1:
        band = 0.01 * 13.5
        entered = te[(te >= 30.0) & (err <= band)][0] - 30.0
        late = (te >= 30.3) & (te < 60.0)
        worst = np.argmax(np.where(late, err, 0.0))
        back = te[late & (te > te[worst]) & (err <= band)]
        stays = te[late & (err > band)].max()
        print(f'step (case 1): within 1 % {entered:.3f} s after the step reaches the delayed '
              f'frame; worst later error {err[worst]:.3f} N m at t_s = {te[worst]:.3f} s, '
              f'within 1 % again from {back[0]:.3f} s and for good from {stays:.3f} s')
    elif case == 2:
        m = (te >= 25.0) & (te < 75.0)
        print(f'slow sine (case 2): RMS error {np.sqrt(np.mean(err[m] ** 2)) / 13.5:.2%} of '
              'the amplitude on [25, 75] s')
    else:
        print(f'no fault: max |f_hat| {np.abs(fe).max():.4f} N m, after 1 s '
              f'{np.abs(fe[te >= 1.0]).max():.4f} N m')


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--quick', action='store_true')
    args = ap.parse_args()
    for law in ('pdsmc',) if args.quick else ('pdsmc', 'pd_comp'):
        ref = loop_row(f'{law}, delayed oracle', scenario(law, 'delayed_oracle'))
        own = loop_row(f'{law}, certified observer + jump detection',
                       scenario(law, 'observer'))
        print(ratios(own, ref))
        # the headline (scripts/benchmarks.py): the own diagnosis against the information limit
        print(f'figure: {law} on its own diagnosis{ratios(own, ref)[2:]}')
        loop_row(f'{law}, oracle', scenario(law, 'oracle'))
        if law == 'pdsmc' and not args.quick:
            print(ratios(loop_row('pdsmc, certified observer, no jump detection', scenario(
                law, 'observer', {'design': 'certified', 'jump_detection': False})), ref))
            print(ratios(loop_row("pdsmc, the paper's observer (Gamma_a 1000)", scenario(
                law, 'observer', {'gains': 'paper'})), ref))
    for case in (1, 2, 0):
        estimation(case)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
