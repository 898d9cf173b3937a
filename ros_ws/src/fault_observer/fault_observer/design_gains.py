"""design-gains: solve the LMI (9) for the observer gains and write them as YAML.

    design-gains [--out gains.yaml] [--gamma 0.5] [--cross-sign printed|derived]
                 [--check-paper]

The file has the keys P, L, Ra and every input of the LMI (A, C, N_bar, D_bar, gamma, Mx, Md,
Ma, rho, mu, epsilon, cross_sign), the solver status, the certificate's eigenvalues and the
solve time. --check-paper asks instead whether some P satisfies (9) for the paper's printed L
and Ra. Exits 1 when the LMI is infeasible or the certificate fails.
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import yaml

from .lmi import PAPER_L, PAPER_RA, DesignError, LMIInputs, design, find_p_for_gains


def design_to_dict(d) -> dict:
    inp = d.inputs
    m = lambda a: np.asarray(a, float).round(10).tolist()  # noqa: E731
    return {
        'P': m(d.P), 'L': m(d.L), 'Ra': m(d.Ra),
        'A': m(inp.A), 'C': m(inp.C), 'N_bar': m(inp.N_bar), 'D_bar': m(inp.D_bar),
        'gamma': float(inp.gamma), 'Mx': float(inp.Mx), 'Md': float(inp.Md),
        'Ma': float(inp.Ma), 'rho': float(inp.rho), 'mu': float(inp.mu),
        'epsilon': float(inp.epsilon), 'cross_sign': inp.cross_sign,
        'status': d.status, 'solve_time_s': float(d.solve_time),
        'pi_eigenvalues': m(d.pi_eigenvalues), 'p_eigenvalues': m(d.p_eigenvalues),
        'observer_poles_real': m(np.real(d.observer_poles)),
    }


def load_gains(path: str) -> tuple[np.ndarray, np.ndarray]:
    """(L, Ra) from a file written by design-gains."""
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
        return np.asarray(data['L'], float), np.atleast_2d(np.asarray(data['Ra'], float))
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
        raise ValueError(f'cannot read gains from {path}: {exc}') from exc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='design-gains', description=__doc__.splitlines()[0])
    ap.add_argument('--out', help='write the gains YAML here')
    ap.add_argument('--gamma', type=float, default=0.5, help='gamma1 + gamma2 fmax')
    ap.add_argument('--cross-sign', choices=('printed', 'derived'), default='printed')
    ap.add_argument('--check-paper', action='store_true',
                    help="check the paper's printed L and Ra instead of designing")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    inp = LMIInputs.for_arm(gamma=a.gamma, cross_sign=a.cross_sign)
    try:
        d = find_p_for_gains(PAPER_L, PAPER_RA, inp) if a.check_paper else design(inp)
    except DesignError as exc:
        print(f'design-gains: {exc}', file=sys.stderr)
        return 1
    total = time.perf_counter() - t0
    what = "paper's L and Ra: a P exists" if a.check_paper else 'designed'
    print(f'{what} ({d.status}); gamma {inp.gamma:g}, cross sign {inp.cross_sign}; '
          f'max eig(Pi) {d.pi_eigenvalues.max():.3g} < -{inp.epsilon:g}; min eig(P) '
          f'{d.p_eigenvalues.min():.3g}; observer poles (real) '
          f'{np.sort(np.real(d.observer_poles)).round(2).tolist()}')
    print(f'L = {np.round(d.L, 3).tolist()}\nRa = {np.round(d.Ra, 4).tolist()}')
    print(f'solver {1e3 * d.solve_time:.1f} ms, total with cvxpy set-up {1e3 * total:.1f} ms')
    if a.out:
        with open(a.out, 'w') as f:
            yaml.safe_dump(design_to_dict(d), f, sort_keys=False)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
