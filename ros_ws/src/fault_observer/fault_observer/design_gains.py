"""design-gains: design the observer gains and write them as YAML.

    design-gains [--design paper_lmi|certified] [--out gains.yaml]
                 paper_lmi: [--gamma 0.5] [--cross-sign printed|derived]
                 certified: [--alpha 20] [--bandwidth 150] [--substep 0.001] [--gamma-a 1]
                            [--no-range]
    design-gains --check-paper [--gamma-a 1000]
    design-gains --check FILE [--gamma-a 1]

--design paper_lmi (the default) solves the LMI (9) of the paper (fault_observer.lmi); the
file has the keys P, L, Ra and every input of the LMI (A, C, N_bar, D_bar, gamma, Mx, Md,
Ma, rho, mu, epsilon, cross_sign), the solver status, the certificate's eigenvalues and the
solve time.

--design certified solves the certified extended-state observer (fault_observer.certified)
and prints its certified decay rate alpha, L2 gain, certified 1 % time, the eigenvalue
margins at the vertices and on a q2 grid off the design grid, and the admissible range of
the Gamma_a factor (certified: a common P exists; frozen: frozen-q2 eigenvalues). The file
has design: certified, L (4x4), Ra (p x 4), gamma_a, P and the certificate. With --gamma-a
the gains are scaled and re-certified.

--check-paper asks whether some P satisfies (9) for the paper's printed L and Ra, and prints
the findings on (9) (lmi module docstring): the conjugation gap of the two signs of Pi12, the
matching residual, the Lipschitz excess of 2 gamma P, the DC loop gain, the paper gains'
critical Gamma_a and the slowest mode at --gamma-a (default 1000).

--check FILE re-certifies a certified gains file (times --gamma-a).

Exit status: 0 done, 1 the LMI is infeasible or its certificate fails, 2 the given gains or
Gamma_a break the certificate (one line on stderr saying why).
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np
import yaml

from .lmi import (PAPER_L, PAPER_RA, DesignError, LMIInputs, conjugation_gap,
                  critical_gamma_a, dc_loop_gain, design, find_p_for_gains,
                  lipschitz_excess, matching_residual, slowest_mode)

DESIGNS = ('paper_lmi', 'certified')
REFUSED = 2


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


def certified_to_dict(gains, cert, spec, status: str = '', solve_time: float = 0.0,
                      gamma_range: dict | None = None) -> dict:
    m = lambda a: np.asarray(a, float).round(10).tolist()  # noqa: E731
    out = {
        'design': 'certified', 'L': m(gains.L), 'Ra': m(gains.Ra),
        'gamma_a': float(gains.gamma_a), 'alpha': float(cert.alpha),
        'bandwidth': float(spec.bandwidth), 'substep': float(spec.substep),
        'segments': int(spec.segments), 'P': m(cert.P),
        'l2_gain': None if cert.l2_gain is None else float(cert.l2_gain),
        'kappa': float(cert.kappa), 'settle_1pct_s': float(cert.settle_1pct),
        'margins': {k: float(v) for k, v in cert.margins.items()},
        'status': status, 'solve_time_s': float(solve_time),
    }
    if gamma_range is not None:
        out['gamma_a_range'] = {k: [float(v) for v in r] for k, r in gamma_range.items()}
    return out


def load_gains(path: str) -> tuple[np.ndarray, np.ndarray]:
    """(L, Ra) from a file written by design-gains."""
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
        return np.asarray(data['L'], float), np.atleast_2d(np.asarray(data['Ra'], float))
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
        raise ValueError(f'cannot read gains from {path}: {exc}') from exc


def load_certified(path: str):
    """(CertifiedGains, CertifiedSpec) from a file written by design-gains --design
    certified."""
    from .certified import CertifiedGains, CertifiedSpec
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
        if data.get('design') != 'certified':
            raise ValueError("not a certified gains file (no 'design: certified')")
        gains = CertifiedGains(L=data['L'], Ra=data['Ra'], gamma_a=float(data['gamma_a']))
        spec = CertifiedSpec(alpha=float(data['alpha']), bandwidth=float(data['bandwidth']),
                             substep=float(data['substep']), segments=int(data['segments']))
        return gains, spec
    except (OSError, KeyError, TypeError, ValueError, AttributeError, yaml.YAMLError) as exc:
        raise ValueError(f'cannot read certified gains from {path}: {exc}') from exc


def _refuse(msg: str) -> int:
    print(f'design-gains: refused: {msg}', file=sys.stderr)
    return REFUSED


def _fmt_range(r) -> str:
    return f'[{r[0]:.4g}, {r[1]:.4g}]'


def _print_certificate(cert, chk, gains) -> None:
    print(f'certified: alpha {cert.alpha:g} 1/s (V = xi\'P xi, V\' <= -2 alpha V for every q2 '
          f'and the Euler substep {cert.substep:g} s: rho {cert.rho:.6f}); L2 gain '
          "f' -> f - f_hat " + ('-' if cert.l2_gain is None else f'{cert.l2_gain:.4g}')
          + f'; kappa {cert.kappa:.4g}; certified 1 % time after a step '
          f'{cert.settle_1pct:.4f} s')
    print('margins at the design points [1/s]: ' + ', '.join(
        f'{k} {v:.4g}' for k, v in cert.margins.items()))
    m = chk.margins()
    print(f'off-grid check at {chk.q2.size} q2 points: certified decay rate >= '
          f'{chk.decay_rate.min():.4g}, Euler rate >= {chk.sampled_rate.min():.4g} 1/s '
          f'(alpha {chk.alpha:g}); frozen poles Re <= {chk.max_real.max():.4g} 1/s; Euler '
          f'spectral radius {chk.spectral_radius.max():.6f} <= rho {chk.rho:.6f}'
          + (f'; ||A_cl||_P <= {chk.p_norm.max():.4g} (bandwidth {chk.bandwidth:g})'
             if 'bandwidth' in m else ''))
    print(f'L = {np.round(gains.L, 4).tolist()}\n'
          f'Gamma_a Ra = {np.round(gains.gamma_a * gains.Ra, 4).tolist()} '
          f'(Gamma_a {gains.gamma_a:g})')


def _off_grid(spec) -> np.ndarray:
    # midpoints of a grid finer than, and offset from, the design grid
    n = 8 * spec.segments
    return -math.pi + (np.arange(n) + 0.5) * (2 * math.pi / n)


def _certified(a) -> int:
    from .certified import (CertificateError, CertifiedSpec, certify_gains,
                            check_certificate, design_certified, gamma_a_range)
    spec = CertifiedSpec(alpha=a.alpha, bandwidth=a.bandwidth, substep=a.substep)
    t0 = time.perf_counter()
    d = design_certified(spec=spec)
    gains, cert = d.gains, d.certificate
    rng = None if a.no_range else gamma_a_range(d)
    if a.gamma_a is not None and a.gamma_a != 1.0:
        gains = gains.scaled(a.gamma_a)
        try:
            cert = certify_gains(gains, spec.alpha, substep=spec.substep, segments=spec.segments)
        except CertificateError as exc:
            extra = '' if rng is None else f' (certified range {_fmt_range(rng["certified"])})'
            return _refuse(f'Gamma_a {a.gamma_a:g}: {exc.reason}{extra}')
    chk = check_certificate(gains, cert.P, spec.alpha, _off_grid(spec), substep=spec.substep,
                            bandwidth=None if a.gamma_a not in (None, 1.0) else spec.bandwidth)
    if not chk.ok:
        return _refuse(chk.reason)
    print(f'certified design ({d.status}), solver {1e3 * d.solve_time:.0f} ms, '
          f'{len(cert.vertices)} vertices over q2 in [-pi, pi]')
    _print_certificate(cert, chk, gains)
    if rng is not None:
        print(f'admissible Gamma_a factor: certified {_fmt_range(rng["certified"])} '
              f'(largest {rng["certified"][1]:.4g}); frozen-q2 eigenvalues '
              f'{_fmt_range(rng["frozen"])}')
    print(f'total {1e3 * (time.perf_counter() - t0):.0f} ms')
    if a.out:
        with open(a.out, 'w') as f:
            yaml.safe_dump(certified_to_dict(gains, cert, spec, d.status, d.solve_time, rng),
                           f, sort_keys=False)
    return 0


def _check_file(a) -> int:
    from .certified import CertificateError, certify_gains, check_certificate
    try:
        gains, spec = load_certified(a.check)
    except ValueError as exc:
        return _refuse(str(exc))
    if a.gamma_a is not None:
        gains = gains.scaled(gains.gamma_a * a.gamma_a)
    try:
        cert = certify_gains(gains, spec.alpha, substep=spec.substep, segments=spec.segments)
    except CertificateError as exc:
        return _refuse(f'{a.check} (Gamma_a {gains.gamma_a:g}): {exc.reason}')
    chk = check_certificate(gains, cert.P, spec.alpha, _off_grid(spec), substep=spec.substep)
    print(f'{a.check}: certified (a common P exists)')
    _print_certificate(cert, chk, gains)
    return 0


def _check_paper(a, inp) -> int:
    gamma_a = 1000.0 if a.gamma_a is None else a.gamma_a
    crit = critical_gamma_a()
    slow, q2 = slowest_mode(PAPER_L, PAPER_RA, gamma_a)
    if gamma_a >= crit:
        return _refuse(f"Gamma_a {gamma_a:g} >= the paper gains' critical Gamma_a {crit:.1f}: "
                       f'frozen error dynamics unstable (max Re lambda {slow:+.3f} 1/s at '
                       f'q2 = {q2:.3f})')
    try:
        d = find_p_for_gains(PAPER_L, PAPER_RA, inp)
    except DesignError as exc:
        print(f'design-gains: {exc}', file=sys.stderr)
        return 1
    print(f"paper's L and Ra: a P satisfies (9) ({d.status}); gamma {inp.gamma:g}, cross sign "
          f'{inp.cross_sign}; max eig(Pi) {d.pi_eigenvalues.max():.3g} < -{inp.epsilon:g}')
    print(f"paper's gains: critical Gamma_a {crit:.2f} (frozen error dynamics [[A - L C, "
          f'-N(q2)], [Gamma_a Ra C, 0]], max over q2); slowest mode at Gamma_a {gamma_a:g}: '
          f'{slow:.4f} 1/s (q2 = {q2:.3f}, time constant {-1.0 / slow:.3f} s)')
    Pi = d.pi_eigenvalues
    dc = dc_loop_gain(PAPER_L, PAPER_RA)
    ratio, _ = lipschitz_excess(d.P)
    print(f'findings on (9): conjugation gap of the two signs of Pi12 '
          f'{conjugation_gap(d.P, d.P @ d.L, d.Ra, inp):.1e}; lambda_min(-Pi) {-Pi.max():.4g} '
          f'<= -Pi22 {inp.rho * inp.Ma - 2.0 / inp.mu:.3g} < rho Ma {inp.rho * inp.Ma:.3g}; '
          f'matching residual min ||C\'Ra\' - P N_bar|| {matching_residual(d.P, inp):.4g} '
          f'(C N = 0); 2 gamma P understates 2 e\'P phi by up to {ratio:.1f}x (cond P '
          f'{np.linalg.cond(d.P):.3g}); DC loop gain Ra L_v^-1 M^-1 N in '
          f'[{dc.min():.4g}, {dc.max():.4g}]')
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='design-gains', description=__doc__.splitlines()[0])
    ap.add_argument('--design', choices=DESIGNS, default='paper_lmi')
    ap.add_argument('--out', help='write the gains YAML here')
    ap.add_argument('--gamma', type=float, default=0.5, help='paper_lmi: gamma1 + gamma2 fmax')
    ap.add_argument('--cross-sign', choices=('printed', 'derived'), default='printed')
    ap.add_argument('--alpha', type=float, default=20.0, help='certified: decay rate [1/s]')
    ap.add_argument('--bandwidth', type=float, default=150.0, help='certified: omega [1/s]')
    ap.add_argument('--substep', type=float, default=1e-3, help='certified: Euler substep [s]')
    ap.add_argument('--gamma-a', type=float, default=None,
                    help='certified / --check: factor on the fault row; --check-paper: the '
                    "paper's Gamma_a (default 1000)")
    ap.add_argument('--no-range', action='store_true',
                    help='certified: skip the admissible Gamma_a range (about 7 s)')
    ap.add_argument('--check-paper', action='store_true',
                    help="check the paper's printed L and Ra instead of designing")
    ap.add_argument('--check', metavar='FILE', help='re-certify a certified gains file')
    a = ap.parse_args(argv)
    if a.gamma_a is not None and not (math.isfinite(a.gamma_a) and a.gamma_a > 0):
        return _refuse(f'Gamma_a must be > 0, got {a.gamma_a}')
    from manip_model import ModelError
    try:
        if a.check:
            return _check_file(a)
        if a.check_paper:
            return _check_paper(a, LMIInputs.for_arm(gamma=a.gamma, cross_sign=a.cross_sign))
        if a.design == 'certified':
            return _certified(a)
    except (DesignError, ModelError) as exc:
        print(f'design-gains: {exc}', file=sys.stderr)
        return 1
    t0 = time.perf_counter()
    inp = LMIInputs.for_arm(gamma=a.gamma, cross_sign=a.cross_sign)
    try:
        d = design(inp)
    except DesignError as exc:
        print(f'design-gains: {exc}', file=sys.stderr)
        return 1
    total = time.perf_counter() - t0
    print(f'designed ({d.status}); gamma {inp.gamma:g}, cross sign {inp.cross_sign}; '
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
