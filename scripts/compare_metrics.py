"""Compare two ftc-report metrics.json files, field by field, for exact equality.

    python scripts/compare_metrics.py BEFORE/metrics.json AFTER/metrics.json
        [--merged NEW=OLD[,OLD...]]...

Lockstep runs are a function of the scenario only, so everything computed from the samples
must be bit-identical: tracking and estimation metrics, divergence, the loop's tick and
command counts, health counters, how the run ended, Table 1's ratios. Left out, as they
depend on the machine and not on the run: wall times and real-time factors, bag paths and
sizes, /diagnostics message counts (1 Hz wall-clock timers), and the relay-delay statistics
(measured on the recorder's receive times). `--merged NEW=OLD,...`: BEFORE's runs recorded
the topics OLD that AFTER's carry in one topic NEW (e.g. the estimate and its residual, once
on /fault_observer/fault and /fault_observer/residual, now on /fault_observer/fault_estimate):
each OLD count must equal NEW's. Prints one line per run and exits 1 on any difference.
"""
from __future__ import annotations

import json
import sys

SKIP_TOP = {'bag', 'bag_bytes', 'relay_delay'}
SKIP_RUN = {'wall_time_s', 'real_time_factor', 'bag', 'bags', 'return_codes', 'plant'}
SKIP_LOOP = {'tick_rate_hz_wall'}


def deterministic(run: dict, merged: dict[str, list[str]] | None = None) -> dict:
    """The fields of a run that must be bit-identical; `merged` {NEW: [OLD, ...]} puts the
    counts of the OLD topics under NEW, or marks them unequal when they differ."""
    out = {k: v for k, v in run.items() if k not in SKIP_TOP}
    out['run'] = {k: v for k, v in run['run'].items() if k not in SKIP_RUN}
    out['loop'] = {k: v for k, v in run['loop'].items() if k not in SKIP_LOOP}
    out['messages'] = {k: v for k, v in run['messages'].items() if k != '/diagnostics'}
    for new, old in (merged or {}).items():
        counts = {out['messages'].pop(t) for t in old if t in out['messages']}
        if counts:
            out['messages'][new] = counts.pop() if len(counts) == 1 else f'unequal {old}'
    return out


def diff(a, b, path: str = '') -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f'{path}{k}: only in {"after" if k in b else "before"}')
            else:
                out += diff(a[k], b[k], f'{path}{k}.')
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in diff(x, y, f'{path}{i}.')]
    return [] if a == b or (a != a and b != b) else [f'{path[:-1]}: {a!r} -> {b!r}']


def main(argv=None) -> int:
    import argparse
    ap = argparse.ArgumentParser(prog='compare_metrics.py', description=__doc__.split('\n\n')[0])
    ap.add_argument('before')
    ap.add_argument('after')
    ap.add_argument('--merged', action='append', default=[], metavar='NEW=OLD[,OLD...]')
    a = ap.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        merged = {new: old.split(',') for new, old in (m.split('=', 1) for m in a.merged)}
    except ValueError:
        ap.error(f'--merged takes NEW=OLD[,OLD...], got {a.merged}')
    before, after = (json.load(open(p)) for p in (a.before, a.after))
    runs_a = {r['name']: deterministic(r, merged) for r in before['runs']}
    runs_b = {r['name']: deterministic(r) for r in after['runs']}
    bad = 0
    for name in sorted(set(runs_a) | set(runs_b)):
        if name not in runs_a or name not in runs_b:
            print(f'{name:42s} only in {"after" if name in runs_b else "before"}')
            bad += 1
            continue
        d = diff(runs_a[name], runs_b[name])
        bad += bool(d)
        print(f'{name:42s} {"identical" if not d else "DIFFERENT: " + "; ".join(d[:4])}')
    d = diff(before['table1_ratio_pd_comp_over_pdsmc'], after['table1_ratio_pd_comp_over_pdsmc'])
    print(f'{"table1_ratio_pd_comp_over_pdsmc":42s} {"identical" if not d else d}')
    bad += bool(d)
    print(f'{len(runs_a)} runs before, {len(runs_b)} after: '
          f'{"bit-identical" if not bad else f"{bad} differ"}')
    return 1 if bad else 0


if __name__ == '__main__':
    raise SystemExit(main())
