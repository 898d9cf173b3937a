"""The README's figure: the loop on its own diagnosis against the information limit.

Fault case 3 (printed), PDSMC + predictor, td = 0.5 s, 200 Hz, 100 s (the main job's
`02_pdsmc_td05_predictor` and `14_pdsmc_td05_predictor_delayed_oracle`), from ftc-sim, which
the graph reproduces to the bit. Writes docs/figures/own_diagnosis.png.

    python scripts/readme_figure.py [--out PATH]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402

from ftc_analysis.scenario import load  # noqa: E402
from ftc_analysis.sim import simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / 'ros_ws' / 'src' / 'ftc_bringup' / 'scenarios' / 'paper'
RUNS = {'own observer': '02_pdsmc_td05_predictor.yaml',
        'delayed oracle (information limit)': '14_pdsmc_td05_predictor_delayed_oracle.yaml'}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--out', default=str(ROOT / 'docs' / 'figures' / 'own_diagnosis.png'))
    out = Path(ap.parse_args().out)
    results = {label: simulate(load(str(PAPER / name))) for label, name in RUNS.items()}
    fig, (ax_e, ax_f) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    for (label, r), style in zip(results.items(), ('-', '--')):
        ax_e.plot(r.t, r.q_des[:, 1] - r.q[:, 1], style, lw=1.0, label=label)
    own = results['own observer']
    ax_f.plot(own.t, own.fault_torque[:, 0], 'k-', lw=1.0, label='true fault f')
    ax_f.plot(own.extras['estimate_t'], own.extras['estimate_f'][:, 0], 'C0--', lw=1.0,
              label='f̂ (certified observer, sample time)')
    ax_e.set_ylabel('e2 = q2,des - q2 [rad]')
    ax_f.set_ylabel('fault [N m]')
    ax_f.set_xlabel('t [s]')
    ax_e.set_title('Case 3, PDSMC + predictor, td = 0.5 s: own diagnosis vs the information limit')
    for ax in (ax_e, ax_f):
        ax.grid(alpha=0.3)
        ax.legend(loc='upper left', fontsize=8)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f'wrote {out}')


if __name__ == '__main__':
    main()
