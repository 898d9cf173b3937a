"""ftc-report: metrics, figures and a report from recorded runs (no ROS needed).

    ftc-report BAG_OR_RUN_DIR [--out DIR] [--quiet]

BAG_OR_RUN_DIR is a bag directory, a scenario directory of ftc-run (scenario.yaml, bag/,
run.json), or a whole ftc-run output directory (one sub-directory per scenario). Writes
metrics.json, figures/*.png, report.md (Table 1 beside the paper's) and report.html (the same
with the figures inlined and interactive time series per run) into --out (default: the
directory given). A corrupt or truncated bag is a one-line error and exit status 1.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import sys
from pathlib import Path

import numpy as np
import yaml

from manip_model import SinusoidalTrajectory

from .bagdata import TRUE_FAULT, BagReadError, RunData, read_run
from .metrics import (PAPER_TABLE1, delay_statistics, estimation_metrics, fault_jumps,
                      jump_recovery, model_metrics, tracking_metrics)
from .progress import Progress
from .scenario import ScenarioError, from_dict, model_theta, true_theta


class ReportError(RuntimeError):
    pass


def find_runs(path: Path) -> list[tuple[str, Path, Path | None]]:
    """(name, bag dir, scenario dir or None) for everything under `path`."""
    if (path / 'metadata.yaml').exists() or any(path.glob('*.mcap')):
        return [(path.name, path, None)]
    if (path / 'bag').is_dir():
        return [(path.name, path / 'bag', path)]
    runs = [(d.name, d / 'bag', d) for d in sorted(path.iterdir()) if (d / 'bag').is_dir()]
    if not runs:
        raise ReportError(f'{path}: no bag, scenario run or ftc-run directory here')
    return runs


def analyse(name: str, data: RunData, scn_dir: Path | None) -> dict:
    scn = None
    run_info = {}
    if scn_dir is not None and (scn_dir / 'scenario.yaml').exists():
        try:
            scn = from_dict(yaml.safe_load((scn_dir / 'scenario.yaml').read_text()))
        except ScenarioError as exc:
            raise ReportError(f'{scn_dir}/scenario.yaml: {exc}') from exc
        if (scn_dir / 'run.json').exists():
            run_info = json.loads((scn_dir / 'run.json').read_text())
    out: dict = {'name': name, 'bag': str(data.path), 'bag_bytes': data.size_bytes,
                 'messages': data.counts, 'run': run_info}
    if scn is not None:
        c = scn['controller']
        out['scenario'] = {'controller': c['type'], 'feedforward': c['feedforward'],
                           'delay_compensation': c['delay_compensation'],
                           'td': scn['network']['delay'],
                           'fault_case': scn['plant']['fault_case'],
                           'fault_case3_form': scn['plant']['fault_case3_form'],
                           'fault_estimate': scn['fault_estimate'],
                           'observer_design': scn['observer'].get('design', 'adaptive'),
                           'rates': scn['rates'], 'duration': scn['duration']}
    js = data.arm_state()
    if js is not None and len(js.stamp) > 1:
        q_des = SinusoidalTrajectory().sample_many(js.stamp)[0]
        e = np.abs(q_des - js.position[:, :2])
        threshold = scn['divergence']['tracking_error'] if scn is not None else 10.0
        bad = np.nonzero(~(np.max(e, axis=1) <= threshold))[0]
        end = bad[0] if len(bad) else len(js.stamp)
        out['diverged_at'] = float(js.stamp[bad[0]]) if len(bad) else None
        if run_info.get('status') == 'safety stop' and run_info.get('plant_time_s') is not None:
            # the plant stopped a runaway arm before the tracking limit was reached
            stop = float(run_info['plant_time_s'])
            if out['diverged_at'] is None or stop < out['diverged_at']:
                out['diverged_at'] = stop
                end = int(np.searchsorted(js.stamp, stop))
        sl = slice(0, max(end, 2))
        out['tracking'] = tracking_metrics(js.stamp[sl], js.position[sl, :2], q_des[sl])
    est, truth = data.estimate(), data.get(TRUE_FAULT)
    if js is not None and len(js.stamp) > 1 and truth is not None and len(truth.stamp):
        out['jumps'] = jump_recovery(js.stamp, js.position[:, :2], q_des,
                                     fault_jumps(truth.stamp, truth.effort[:, 0]))
    if est is not None and truth is not None and len(est.stamp) and len(truth.stamp):
        # both torques per joint, N f_hat and N f: joint 1's (N = [1, 1]^T by default: f)
        out['estimation'] = estimation_metrics(est.stamp, est.effort[:, 0], truth.stamp,
                                               truth.effort[:, 0])
    if scn is not None and js is not None and len(js.stamp) > 1:
        # the model the run held (or learnt, on /fault_observer/model) against the true arm
        learnt = data.get('/fault_observer/model')
        if learnt is not None and len(learnt.stamp) and learnt.position is not None \
                and learnt.position.shape[1] == 9:
            out['model'] = {'learnt': True, **model_metrics(
                learnt.stamp, learnt.position, true_theta(scn, learnt.stamp))}
        else:
            t = js.stamp[[0, -1]]
            out['model'] = {'learnt': False, **model_metrics(
                t, np.tile(model_theta(scn), (2, 1)), true_theta(scn, t))}
    if '/fault_observer/model' in data.topics or '/fault_observer/diagnosis' in data.events:
        out['diagnosis'] = recorded_diagnoses(data)  # (a learning run's: ftc-sim's the same)
    delayed = data.get('/joint_states_delayed')
    if delayed is not None and len(delayed.stamp):
        out['relay_delay'] = delay_statistics(delayed.stamp, delayed.log)
    cmd = data.get('/ftc_controller/command_stamped')
    if cmd is not None and len(cmd.stamp) > 1:
        acted = np.isfinite(cmd.effort[:, 0]) if cmd.effort is not None else np.zeros(0, bool)
        span = cmd.stamp[-1] - cmd.stamp[0]
        out['loop'] = {'ticks': int(len(cmd.stamp)), 'commands': int(acted.sum()),
                       'tick_rate_hz_sim': float((len(cmd.stamp) - 1) / span) if span else None}
        if run_info.get('wall_time_s'):
            out['loop']['tick_rate_hz_wall'] = len(cmd.stamp) / run_info['wall_time_s']
    ctl = data.diagnostics.get('ftc_controller', {})
    # the plant's typed run status (ftc-run's run.json); a bare bag has only /diagnostics
    plant = run_info.get('plant') or {}
    if not plant:
        d = data.diagnostics.get('manip_plant: physics', {})
        plant = {'reason': d.get('stopped_reason'), 'commands_rejected': d.get('commands_rejected')}
    out['health'] = {'lockstep_stalls': ctl.get('lockstep_stalls'),
                     'controller_diverged_at': ctl.get('diverged_at'),
                     'plant_stopped': plant.get('reason') or None,
                     'commands_rejected': plant.get('commands_rejected')}
    return out


def recorded_diagnoses(data: RunData) -> list[dict]:
    """The observer's step diagnoses in a bag (/fault_observer/diagnosis), as records of
    fault_observer.model_change.diagnosis_record in plant time; one that does not read is
    left out with its reason as {'unreadable': ...}."""
    from fault_observer.model_change import diagnosis_record
    out = []
    for _, _, _, values in data.events.get('/fault_observer/diagnosis', []):
        try:
            r = diagnosis_record(values)
        except ValueError as exc:
            out.append({'unreadable': str(exc)})
            continue
        r['onset'] -= data.origin
        r['decided'] -= data.origin
        out.append(r)
    return out


# -- figures ----------------------------------------------------------------------------------
def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def fault_figure(data: RunData, title: str, path: Path) -> bool:
    est, truth = data.estimate(), data.get(TRUE_FAULT)
    if est is None or truth is None:
        return False
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.plot(truth.stamp, truth.effort[:, 0], 'k-', lw=1.2, label='fault f')
    ax.plot(est.stamp, est.effort[:, 0], 'r--', lw=1.0, label='estimate f_hat')
    ax.set_xlabel('sample time t [s]')
    ax.set_ylabel('[N m]')
    ax.set_title(title, fontsize=9)
    ax.legend(loc='best', fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def tracking_figure(data: RunData, joint: int, title: str, path: Path) -> bool:
    js = data.arm_state()
    if js is None or len(js.stamp) < 2:
        return False
    qd = SinusoidalTrajectory().sample_many(js.stamp)[0][:, joint]
    plt = _plt()
    fig, (a, b) = plt.subplots(2, 1, figsize=(7, 4.6), sharex=True)
    a.plot(js.stamp, qd, 'k-', lw=1.2, label=f'desired qd{joint + 1}')
    a.plot(js.stamp, js.position[:, joint], 'b--', lw=1.0, label=f'actual q{joint + 1}')
    a.set_ylabel('[rad]')
    a.legend(loc='best', fontsize=8)
    a.set_title(title, fontsize=9)
    b.plot(js.stamp, qd - js.position[:, joint], 'r-', lw=0.8)
    b.set_ylabel(f'error e{joint + 1} [rad]')
    b.set_xlabel('t [s]')
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _label(m: dict) -> str:
    s = m.get('scenario')
    if not s:
        return m['name']
    # a law of another package is named as it is registered
    ctl = {'pd_comp': 'PD + comp', 'pdsmc': 'PDSMC'}.get(s['controller'], s['controller'])
    if s['controller'] == 'pd_comp':
        ctl += f" ({s['feedforward']} ff)"
    comp = {'oracle': 'compensating the true fault (oracle)',
            'delayed_oracle': 'compensating the true fault td late (delayed oracle)',
            'observer': f"compensating f_hat ({s.get('observer_design', 'adaptive')} observer)",
            'zero': 'no fault compensation'}[s['fault_estimate']]
    case = f"fault case {s['fault_case']}" + (f" ({s['fault_case3_form']})"
                                             if s['fault_case'] == 3 else '')
    return (f"{ctl}, td = {s['td']:g} s, delay compensation {s['delay_compensation']}, "
            f"{case}, {comp}")


def paper_figures(runs: dict[str, tuple[RunData, dict]], fig_dir: Path) -> dict[str, str]:
    """Figures 1-7 of the paper from the runs that match them; every run also gets its own."""
    made = {}
    fig_dir.mkdir(parents=True, exist_ok=True)
    for name, (data, m) in runs.items():
        if fault_figure(data, _label(m), fig_dir / f'fault_{name}.png'):
            made[f'fault_{name}'] = f'figures/fault_{name}.png'
        for j in (0, 1):
            if tracking_figure(data, j, _label(m), fig_dir / f'tracking_{name}_joint{j + 1}.png'):
                made[f'tracking_{name}_joint{j + 1}'] = f'figures/tracking_{name}_joint{j + 1}.png'

    def pick(**want):
        for name, (data, m) in runs.items():
            s = m.get('scenario') or {}
            if all(s.get(k) == v for k, v in want.items()):
                return name, data, m
        return None

    # the paper's setting: td = 0.5 s with the predictor, the loop closed on the observer's
    # own estimate (the certified design where there is one); case 3 in its printed form
    base = dict(td=0.5, delay_compensation='predictor', fault_estimate='observer')
    if any((m.get('scenario') or {}).get('observer_design') == 'certified'
           for _, m in runs.values()):
        base['observer_design'] = 'certified'
    for n, case in ((1, 1), (2, 2), (3, 3)):
        form = {'fault_case3_form': 'printed'} if case == 3 else {}
        hit = pick(fault_case=case, controller='pdsmc', **base, **form)
        if hit and fault_figure(hit[1], f'Figure {n}: ' + _label(hit[2]),
                                fig_dir / f'fig{n}_fault_case{case}.png'):
            made[f'fig{n}'] = f'figures/fig{n}_fault_case{case}.png'
    for n, ctl, joint in ((4, 'pd_comp', 0), (5, 'pd_comp', 1), (6, 'pdsmc', 0),
                          (7, 'pdsmc', 1)):
        extra = {'feedforward': 'corrected'} if ctl == 'pd_comp' else {}
        hit = pick(fault_case=3, fault_case3_form='printed', controller=ctl, **base, **extra)
        if hit and tracking_figure(hit[1], joint, f'Figure {n}: ' + _label(hit[2]),
                                   fig_dir / f'fig{n}_{ctl}_joint{joint + 1}.png'):
            made[f'fig{n}'] = f'figures/fig{n}_{ctl}_joint{joint + 1}.png'
    return made


# -- report -------------------------------------------------------------------------------------
def _fmt(v, spec='.4f') -> str:
    return '-' if v is None else format(v, spec)


def report_blocks(metrics: dict, figures: dict) -> list[tuple]:
    """The report's content, rendered as report.md by `to_markdown` and as report.html by
    report_html (one table builder for both): ('h1' | 'h2' | 'p', text), ('table', header,
    rows of cells), ('images', [(key, path)]), ('links', text, [(key, path)])."""
    runs = metrics['runs']
    blocks: list[tuple] = [
        ('h1', 'FTC experiments: report'),
        ('p', 'Generated by `ftc-report` from the bags. Tracking error e = qd - q at the '
              'joint_states rate of each run (stated per row); mean = mean |e| over both '
              'joints, norm = 2-norm of all samples (grows with sqrt(rate): compare ratios).'),
        ('h2', 'Table 1 beside the paper'),
        ('p', 'Fault case 3; "bounded" no: stopped at the tracking limit or by the plant\'s '
              'safety stop, metrics up to then.')]
    rows = []
    for m in runs:
        s, tr = m.get('scenario') or {}, m.get('tracking')
        if not tr or s.get('fault_case', 3) != 3:
            continue  # Table 1 is the fault case 3 experiment
        paper = PAPER_TABLE1.get(s.get('controller'), {})
        ctl = s.get('controller', '?') + (f" ({s['feedforward']})"
                                         if s.get('controller') == 'pd_comp' else '')
        bounded = ('yes' if m.get('diverged_at') is None
                   else f"diverged at {m['diverged_at']:.2f} s")
        rows.append([m['name'], ctl, _source(s), _fmt(s.get('td'), 'g'),
                     s.get('delay_compensation', '?'), f"{tr['sample_rate_hz']:.0f}",
                     f"{tr['mean_abs_error']:.4f}", f"{tr['norm_error']:.3f}",
                     f"{tr['rms_error'][0]:.4f} / {tr['rms_error'][1]:.4f}", bounded,
                     _fmt(paper.get('mean')), _fmt(paper.get('norm'), '.3f')])
    blocks.append(('table', ['run', 'controller', 'f_hat', 'td [s]', 'delay comp.',
                             'rate [Hz]', 'mean [rad]', 'norm [rad]', 'RMS q1 / q2 [rad]',
                             'bounded', 'paper mean', 'paper norm'], rows))
    ratio = _table_ratio(runs)
    if ratio:
        blocks.append(('p', f"PD + comp / PDSMC at td = 0.5 s with the predictor, compensating "
                            f"the observer's estimate: mean {ratio['mean']:.2f}x, norm "
                            f"{ratio['norm']:.2f}x (paper: 4.39x, 4.15x)."))
    blocks += jump_section(runs)
    rows = []
    for m in runs:
        e = m.get('estimation')
        if not e or 'rms_error' not in e:
            continue
        rows.append([m['name'], str((m.get('scenario') or {}).get('fault_case', '?')),
                     f"{e['rms_error']:.4f}", _fmt(e['detected_at'], '.3f'),
                     _fmt(e['detection_delay'], '.3f'), _fmt(e['max_error_after_convergence'])])
    blocks += [('h2', 'Fault estimation'),
               ('table', ['run', 'fault case', 'RMS error [N m]', 'detected at [s]',
                          'detection delay [s]', 'max error after convergence [N m]'], rows),
               ('p', 'Times are sample times (the observer runs in the delayed frame: add td '
                     'for when the estimate exists). Max error after convergence excludes 3 s '
                     'after the onset and after each jump of the true fault.')]
    rows = []
    for m in runs:
        md = m.get('model')
        if not md or (not md['learnt'] and md['relative_error_end'] == 0.0
                      and md['relative_error_start'] == 0.0):
            continue  # the model is the true arm: nothing to say
        rows.append([m['name'], 'learnt' if md['learnt'] else 'fixed',
                     f"{100 * md['relative_error_start']:.1f}",
                     f"{100 * md['relative_error_end']:.2f}",
                     _fmt(md['within_tolerance_from'], '.2f'),
                     _fmt(md['friction_error_end'], '.3f')])
    if rows:
        blocks += [('h2', 'The arm model'),
                   ('table', ['run', 'model', 'inertial error at the start [%]',
                              'at the end [%]', 'within 2 % from [s]',
                              'friction error at the end'], rows),
                   ('p', "The model's base parameters (manip_model.identification) against the "
                         "true arm's, payload included: the largest relative error of the "
                         'inertial ones; friction in N m s/rad and N m. A fixed model is '
                         "within 2 % only if it is the true arm.")]
    rows = []
    for m in runs:
        for d in m.get('diagnosis', []):
            if 'unreadable' in d:
                rows.append([m['name'], 'unreadable', '-', '-', '-', d['unreadable']])
                continue
            size = (f"{d['size'][0]:+.3f} kg on m2" if d['kind'] == 'model' else
                    ' '.join(f'{v:+.2f}' for v in d['size']) + ' N m')
            rows.append([m['name'], 'model change' if d['kind'] == 'model' else 'actuator fault',
                         f"{d['onset']:.3f}", f"{d['decided']:.3f}", size,
                         f"{d['rss_ratio']:.3g}"])
    if rows:
        blocks += [('h2', 'Steps told apart'),
                   ('table', ['run', 'diagnosis', 'seen at [s]', 'told at [s]', 'size',
                              'RSS ratio'], rows),
                   ('p', "Each step of what the learning observer's model left unexplained, "
                         'tested over the samples after it as an actuator fault and as a '
                         "payload (fault_observer.model_change): the RSS ratio is the payload "
                         "fit's residual over the fault fit's (at or below step_ratio: a model "
                         'change).')]
    blocks.append(('h2', 'Runs'))
    rows = []
    for m in runs:
        r, d, lp = m.get('run', {}), m.get('relay_delay', {}), m.get('loop', {})
        rows.append([m['name'], _fmt(r.get('plant_time_s'), '.1f'),
                     _fmt(r.get('wall_time_s'), '.1f'), _fmt(r.get('real_time_factor'), '.2f'),
                     str(lp.get('ticks', '-')),
                     f"{_fmt(d.get('mean'), '.4f')} / {_fmt(d.get('max'), '.4f')}",
                     str(m['health'].get('lockstep_stalls') or 0),
                     f"{m['bag_bytes'] / 2**20:.1f}", str(r.get('status', '-'))])
    blocks.append(('table', ['run', 'plant time [s]', 'wall [s]', 'real-time factor', 'ticks',
                             'relay delay mean / max [s]', 'lockstep stalls', 'bag [MiB]',
                             'status'], rows))
    if figures:
        blocks += [('h2', 'Figures'),
                   ('images', [(k, figures[k]) for k in sorted(figures) if k.startswith('fig')]),
                   ('links', 'Per run: ', [(k, v) for k, v in sorted(figures.items())
                                           if not k.startswith('fig')])]
    return blocks


def to_markdown(blocks: list[tuple]) -> str:
    out = []
    for kind, *body in blocks:
        if kind in ('h1', 'h2'):
            out.append('#' * int(kind[1]) + ' ' + body[0])
        elif kind == 'p':
            out.append(body[0])
        elif kind == 'table':
            header, rows = body
            out.append('\n'.join(['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header),
                                  *('| ' + ' | '.join(r) + ' |' for r in rows)]))
        elif kind == 'images':
            out.append('\n'.join(f'![{k}]({v})' for k, v in body[0]))
        elif kind == 'links':
            out.append(body[0] + ', '.join(f'[{k}]({v})' for k, v in body[1]))
    return '\n\n'.join(out) + '\n'


def write_report(metrics: dict, figures: dict, path: Path) -> str:
    text = to_markdown(report_blocks(metrics, figures))
    path.write_text(text)
    return text


def _source(s: dict) -> str:
    src = s.get('fault_estimate', '?')
    return f"observer ({s.get('observer_design', 'adaptive')})" if src == 'observer' else src


def _reference(runs: list[dict], m: dict, source: str) -> dict | None:
    """The run that differs from `m` only in compensating `source` instead."""
    keys = ('controller', 'feedforward', 'td', 'delay_compensation', 'fault_case',
            'fault_case3_form', 'rates')
    s = m.get('scenario') or {}
    for r in runs:
        o = r.get('scenario') or {}
        if o.get('fault_estimate') == source and all(o.get(k) == s.get(k) for k in keys):
            return r
    return None


def jump_section(runs: list[dict]) -> list[tuple]:
    """Per fault jump: peak deviation and time to re-converge below 0.05 rad, beside the
    delayed oracle's (the information limit on td-late data) as a ratio."""
    rows = []
    for m in runs:
        s = m.get('scenario') or {}
        if not m.get('jumps') or s.get('fault_estimate') == 'delayed_oracle':
            continue
        ref = _reference(runs, m, 'delayed_oracle')
        ref_jumps = {round(j['t'], 3): j for j in (ref or {}).get('jumps', [])}
        for j in m['jumps']:
            r = ref_jumps.get(round(j['t'], 3))
            ratio = f"{j['peak_rad'] / r['peak_rad']:.2f}" if r and r['peak_rad'] > 0 else '-'
            rows.append([m['name'], _source(s), f"{j['t']:.2f}", f"{j['peak_rad']:.3f}",
                         _fmt(j['reconverged_s'], '.2f'), _fmt(r and r['peak_rad'], '.3f'),
                         _fmt(r and r['reconverged_s'], '.2f'), ratio])
    if not rows:
        return []
    return [('h2', 'Fault jumps'),
            ('p', 'Per jump of the true fault: peak of max |q_des - q| until the next jump (10 s '
                  'at most) and the time until it stays below 0.05 rad ("-": not within the '
                  'window), beside the run that compensates the delayed oracle instead.'),
            ('table', ['run', 'f_hat', 'jump at [s]', 'peak [rad]', 're-converged after [s]',
                       'delayed oracle peak [rad]', 'its re-convergence [s]',
                       'peak / delayed oracle'], rows)]


def _table_ratio(runs: list[dict]) -> dict | None:
    def find(ctl, ff=None):
        for m in runs:
            s = m.get('scenario') or {}
            if (s.get('controller') == ctl and s.get('td') == 0.5 and s.get('fault_case') == 3
                    and s.get('delay_compensation') == 'predictor' and m.get('tracking')
                    and s.get('fault_estimate', 'observer') == 'observer'
                    and s.get('observer_design', 'certified') == 'certified'
                    and (ff is None or s.get('feedforward') == ff)):
                return m['tracking']
        return None
    a, b = find('pd_comp', 'corrected'), find('pdsmc')
    if not a or not b:
        return None
    return {'mean': a['mean_abs_error'] / b['mean_abs_error'],
            'norm': a['norm_error'] / b['norm_error']}


def build(path: Path, out: Path | None = None, progress=None) -> dict:
    """Metrics, figures and the report of the runs under `path`, written to `out` (default
    `path`). progress(name, fraction): while each run is read, and at 1 once it is analysed."""
    out = out or path
    runs = {}
    for name, bag, scn_dir in find_runs(path):
        report = None if progress is None else (lambda f, n=name: progress(n, f))
        data = read_run(bag, progress=report)
        runs[name] = (data, analyse(name, data, scn_dir))
        if progress is not None:
            progress(name, 1.0)
    out.mkdir(parents=True, exist_ok=True)
    figures = paper_figures(runs, out / 'figures')
    metrics = {'runs': [m for _, m in runs.values()],
               'table1_ratio_pd_comp_over_pdsmc': _table_ratio([m for _, m in runs.values()]),
               'paper_table1': PAPER_TABLE1, 'figures': figures}
    (out / 'metrics.json').write_text(json.dumps(metrics, indent=2))
    write_report(metrics, figures, out / 'report.md')
    from .report_html import write_html  # plotly loads only here
    write_html(out / 'report.html', report_blocks(metrics, figures), figures,
               [(name, _label(m), data, m) for name, (data, m) in runs.items()])
    return metrics


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='ftc-report', description=__doc__.split('\n\n')[0])
    ap.add_argument('path', help='a bag, an ftc-run scenario directory, or an ftc-run output')
    ap.add_argument('--out', help='where to write (default: the path given)')
    ap.add_argument('--quiet', action='store_true', help='no progress lines')
    args = ap.parse_args(argv)
    path = Path(args.path)
    if not path.exists():
        print(f'ftc-report: {path}: no such file or directory', file=sys.stderr)
        return 1
    try:
        # one bar over the runs, on stderr (stdout carries the table); a run counts as done
        # once read and analysed
        bar = None if args.quiet else Progress('ftc-report', len(find_runs(path)), 'runs')
        index: dict[str, int] = {}

        def progress(name: str, fraction: float) -> None:
            bar.update_to(index.setdefault(name, len(index)) + fraction, name)
        with bar or contextlib.nullcontext():
            metrics = build(path, Path(args.out) if args.out else None,
                            None if bar is None else progress)
    except (BagReadError, ReportError) as exc:
        print(f'ftc-report: {exc}', file=sys.stderr)
        return 1
    except OSError as exc:  # e.g. a file given for a directory, an unreadable directory
        print(f'ftc-report: {exc.filename or path}: {exc.strerror or exc}', file=sys.stderr)
        return 1
    out = Path(args.out) if args.out else path
    print((out / 'report.md').read_text().split('## Fault estimation')[0].rstrip())
    print(f"\nftc-report: {len(metrics['runs'])} runs -> {out / 'report.md'}, "
          f"{out / 'report.html'}, {out / 'metrics.json'}, {len(metrics['figures'])} figures")
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
