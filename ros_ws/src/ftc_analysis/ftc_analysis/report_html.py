"""report.html: report.md's tables and figures in one self-contained page, with interactive
time series of every run (plotly, its JavaScript inlined: the page opens from disk offline).

    python -m ftc_analysis.report_html REPORT.html [--screenshot PNG]

checks a written page in headless Chromium with the network off (no console errors, every
image loaded, every plot drawn, no request leaving the page) and saves a screenshot (default:
report.png beside it); exit status 1 when a check fails, 2 without Chromium.
"""
from __future__ import annotations

import argparse
import base64
import html
import json
import os
import re
import select
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from manip_model import SinusoidalTrajectory

from .bagdata import TRUE_FAULT, RunData

Run = tuple[str, str, RunData, dict]  # name, title, its data, its metrics (report.analyse)
MAX_POINTS = 3000  # per trace: the 17-run paper set makes a 13 MB page
PLOT_HEIGHT = 950  # px, four rows


# -- data ---------------------------------------------------------------------------------------
def decimate(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS):
    """(t, y) reduced to at most `max_points` samples: the min and the max of each of
    max_points / 2 buckets, so spikes and fault jumps survive (plain striding would drop
    them). Non-finite samples (ticks without a command) are left out."""
    ok = np.isfinite(t) & np.isfinite(y)
    t, y = t[ok], y[ok]
    n = len(t)
    if n <= max_points:
        return t, y
    buckets = max(max_points // 2, 1)
    edges = np.linspace(0, n, buckets + 1).astype(int)
    starts = edges[:-1]
    lo = np.minimum.reduceat(y, starts)
    hi = np.maximum.reduceat(y, starts)
    # the index of each bucket's min and max: its first sample equal to the reduced value
    bucket = np.repeat(np.arange(buckets), np.diff(edges))
    keep = np.zeros(n, bool)
    for target in (lo, hi):
        hit = np.nonzero(y == target[bucket])[0]
        first = np.unique(bucket[hit], return_index=True)[1]
        keep[hit[first]] = True
    return t[keep], y[keep]


def _series(data: RunData) -> dict[str, list[tuple[str, np.ndarray, np.ndarray, dict]]]:
    """The traces of each plot row: (name, t, y, line style), full resolution."""
    rows: dict[str, list] = {'q': [], 'e': [], 'f': [], 'u': []}
    colours = ('#1f77b4', '#ff7f0e')
    js = data.arm_state()
    if js is not None and js.position is not None and len(js.stamp) > 1:
        q_des = SinusoidalTrajectory().sample_many(js.stamp)[0]
        for j in range(min(2, js.position.shape[1])):
            c = colours[j]
            rows['q'].append((f'q_des{j + 1}', js.stamp, q_des[:, j],
                              {'color': c, 'dash': 'dash', 'width': 1}))
            rows['q'].append((f'q{j + 1}', js.stamp, js.position[:, j],
                              {'color': c, 'width': 1.5}))
            rows['e'].append((f'e{j + 1}', js.stamp, q_des[:, j] - js.position[:, j],
                              {'color': c, 'width': 1}))
    truth, est = data.get(TRUE_FAULT), data.estimate()
    # both carry torques per joint, N f and N f_hat (N = [1, 1]^T by default): joint 1's is f
    if truth is not None and truth.effort is not None and len(truth.stamp):
        rows['f'].append(('f (true)', truth.stamp, truth.effort[:, 0],
                          {'color': 'black', 'width': 1.5}))
    if est is not None and est.effort is not None and len(est.stamp):
        rows['f'].append(('f_hat', est.stamp, est.effort[:, 0],
                          {'color': '#d62728', 'dash': 'dash', 'width': 1.2}))
    cmd = data.get('/ftc_controller/command_stamped')
    if cmd is not None and cmd.effort is not None and len(cmd.stamp):
        for j in range(min(2, cmd.effort.shape[1])):
            rows['u'].append((f'u{j + 1}', cmd.stamp, cmd.effort[:, j],
                              {'color': colours[j], 'width': 1}))
    return rows


ROW_TITLES = {'q': 'joint positions q, q_des [rad]', 'e': 'tracking error e = q_des - q [rad]',
              'f': 'fault f and estimate f_hat [N m]', 'u': 'commands u [N m]'}


def run_figure(data: RunData, marks: tuple | list = (), max_points: int = MAX_POINTS):
    """One plotly figure of a run: a row per quantity on one linked time axis (zooming one row
    zooms all), dotted lines at `marks` (the fault's onset and jumps); None without data."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    rows = {}
    for key, traces in _series(data).items():
        kept = [(name, *decimate(np.asarray(t, float), np.asarray(y, float), max_points), line)
                for name, t, y, line in traces]
        if kept := [k for k in kept if len(k[1])]:  # a trace without a finite sample: none
            rows[key] = kept
    if not rows:
        return None
    fig = make_subplots(rows=len(rows), cols=1, shared_xaxes=True, vertical_spacing=0.05,
                        subplot_titles=[ROW_TITLES[k] for k in rows])
    for r, traces in enumerate(rows.values(), start=1):
        for name, t, y, line in traces:
            # float32 halves the embedded data (plotly base64-encodes numpy arrays)
            fig.add_trace(go.Scatter(x=t.astype(np.float32), y=y.astype(np.float32),
                                     name=name, mode='lines', line=line, legendgroup=name),
                          row=r, col=1)
    for t in marks:
        fig.add_shape(type='line', x0=t, x1=t, xref='x', y0=0, y1=1, yref='paper',
                      line={'color': 'grey', 'width': 1, 'dash': 'dot'})
    fig.update_xaxes(title_text='sample time t [s]', row=len(rows), col=1)
    fig.update_layout(template='plotly_white', height=PLOT_HEIGHT if len(rows) == 4
                      else 250 * len(rows) + 100, margin={'l': 60, 'r': 20, 't': 70, 'b': 50},
                      hovermode='x', legend={'orientation': 'h', 'x': 0, 'y': 1.03,
                                             'yanchor': 'bottom'})
    return fig


def _marks(m: dict) -> list[float]:
    onset = (m.get('estimation') or {}).get('true_onset')
    marks = [onset] if onset is not None else []
    return marks + [j['t'] for j in m.get('jumps') or [] if j.get('t') is not None]


# -- page ---------------------------------------------------------------------------------------
STYLE = """
body { font-family: sans-serif; margin: 1.5em auto; max-width: 1300px; padding: 0 1em;
       color: #222; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: left; }
th { background: #f0f0f0; }
tr:nth-child(even) td { background: #fafafa; }
code { background: #f3f3f3; padding: 0 0.2em; }
figure { margin: 0.5em 0; }
figure img { max-width: 100%; }
.thumbs { display: flex; flex-wrap: wrap; gap: 0.5em; }
.thumbs figure { width: 32%; min-width: 300px; }
figcaption { font-size: 0.8em; color: #555; }
section.run { border-top: 1px solid #ddd; margin-top: 1.5em; }
.missing { color: #a00; }
"""


def _inline(text: str) -> str:
    """Markdown's inline code (`x`) as <code>, everything else escaped."""
    return re.sub(r'`([^`]*)`', r'<code>\1</code>', html.escape(text, quote=False))


def _anchor(key: str) -> str:
    return 'fig-' + re.sub(r'[^A-Za-z0-9_-]', '-', key)


def _img(key: str, rel: str, base: Path) -> str:
    try:
        payload = base64.b64encode((base / rel).read_bytes()).decode('ascii')
    except OSError:
        return f'<p class="missing">{html.escape(key)}: {html.escape(rel)} is missing</p>'
    return (f'<figure id="{_anchor(key)}"><img alt="{html.escape(key)}" '
            f'src="data:image/png;base64,{payload}"><figcaption>{html.escape(key)}'
            f'</figcaption></figure>')


def _blocks_html(blocks: list[tuple], base: Path, per_run: set[str]) -> list[str]:
    """report.md's blocks (report.report_blocks) as HTML; per-run figures are shown in their
    run's section, so their links point there."""
    out = []
    for kind, *body in blocks:
        if kind in ('h1', 'h2'):
            out.append(f'<{kind}>{_inline(body[0])}</{kind}>')
        elif kind == 'p':
            out.append(f'<p>{_inline(body[0])}</p>')
        elif kind == 'table':
            header, rows = body
            out.append('<table><thead><tr>' + ''.join(f'<th>{_inline(h)}</th>' for h in header)
                       + '</tr></thead><tbody>'
                       + ''.join('<tr>' + ''.join(f'<td>{_inline(c)}</td>' for c in r) + '</tr>'
                                 for r in rows) + '</tbody></table>')
        elif kind == 'images':
            out.append(''.join(_img(k, v, base) for k, v in body[0]))
        elif kind == 'links':
            out.append(f'<p>{_inline(body[0])}' + ', '.join(
                f'<a href="#{_anchor(k)}">{html.escape(k)}</a>' if k in per_run
                else html.escape(k) for k, _ in body[1]) + '</p>')
    return out


def render(blocks: list[tuple], figures: dict[str, str], runs: list[Run], base: Path,
           max_points: int = MAX_POINTS) -> str:
    """The page: `blocks` as tables and text, then a section per run (name, title, data,
    metrics) with its interactive plot and its figures; figure paths are relative to `base`."""
    import plotly.io as pio
    from plotly.offline import get_plotlyjs

    # each run's own figures, by report.paper_figures' names for them
    per_run = {name: [(k, figures[k]) for k in (f'fault_{name}', f'tracking_{name}_joint1',
                                                f'tracking_{name}_joint2') if k in figures]
               for name, *_ in runs}
    shown = {k for items in per_run.values() for k, _ in items}
    body = _blocks_html(blocks, base, shown)
    body += ['<h2 id="time-series">Time series per run</h2>',
             f'<p>Drag to zoom (one row zooms all: the time axes are linked), double-click to '
             f'reset. At most {max_points} points per trace (the minimum and maximum of each '
             f'interval, so spikes and jumps stay visible); dotted lines: onset and jumps of '
             f'the true fault.</p>',
             '<p>' + ' | '.join(f'<a href="#run-{html.escape(n)}">{html.escape(n)}</a>'
                                for n, *_ in runs) + '</p>']
    config = {'displaylogo': False, 'responsive': True}
    for name, title, data, m in runs:
        body.append(f'<section class="run" id="run-{html.escape(name)}">'
                    f'<h3>{html.escape(name)}</h3><p>{html.escape(title)}</p>')
        fig = run_figure(data, _marks(m), max_points)
        if fig is not None:
            body.append(pio.to_html(fig, include_plotlyjs=False, full_html=False,
                                    config=config, div_id=f'plot-{name}'))
        else:
            body.append('<p class="missing">no time series in this bag</p>')
        body.append('<div class="thumbs">' + ''.join(_img(k, v, base) for k, v in per_run[name])
                    + '</div></section>')
    title = next((b[1] for b in blocks if b[0] == 'h1'), 'report')
    # plotly.js inlined once in the head: no CDN, the page works from disk without a network
    return ('<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<title>{html.escape(title)}</title><style>{STYLE}</style>\n'
            f'<script type="text/javascript">{get_plotlyjs()}</script>\n</head><body>\n'
            + '\n'.join(body) + '\n</body></html>\n')


def write_html(path: Path, blocks: list[tuple], figures: dict[str, str], runs: list[Run],
               max_points: int = MAX_POINTS) -> Path:
    path.write_text(render(blocks, figures, runs, path.parent, max_points), encoding='utf-8')
    return path


# -- checking a page in headless Chromium -------------------------------------------------------
CHROMIUM_FLAGS = ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic',
                  '--no-first-run', '--disable-background-networking',
                  '--disable-component-update', '--disable-sync', '--disable-dev-shm-usage',
                  '--disable-extensions', '--remote-debugging-pipe']

# in the page: what loaded and what was drawn; `ready` once plotly has drawn every plot div
PAGE_CHECK = """(() => {
  const imgs = [...document.images];
  const plots = [...document.querySelectorAll('.plotly-graph-div')];
  const drawn = d => {
    const lines = [...d.querySelectorAll('.main-svg .scatterlayer path.js-line')]
      .filter(p => (p.getAttribute('d') || '').length > 10);
    return d.classList.contains('js-plotly-plot') && d.data && lines.length >= d.data.length;
  };
  return {
    ready: document.readyState === 'complete' && plots.every(drawn),
    images: imgs.length,
    broken_images: imgs.filter(i => !(i.complete && i.naturalWidth > 0))
                       .map(i => i.alt || i.src.slice(0, 40)),
    plots: plots.length,
    empty_plots: plots.filter(d => !drawn(d)).map(d => d.id),
    height: Math.ceil(document.documentElement.scrollHeight),
  };
})()"""

LOCAL_SCHEMES = ('file:', 'data:', 'about:', 'blob:')


def chromium() -> str | None:
    return shutil.which('chromium') or shutil.which('chromium-browser')


class DevTools:
    """The Chrome DevTools protocol over --remote-debugging-pipe (fd 3 in, fd 4 out, messages
    ended by NUL): no websocket client and no browser download needed."""

    def __init__(self, exe: str, profile: Path) -> None:
        to_browser, self._w = os.pipe()
        self._r, from_browser = os.pipe()
        # bash (dash takes single-digit descriptors only) moves them to 3 and 4: keep them
        # clear of those numbers first
        ends = [fcntl_dup(to_browser), fcntl_dup(from_browser)]
        self.proc = subprocess.Popen(
            ['bash', '-c', f'exec "$0" "$@" 3<&{ends[0]} 4>&{ends[1]} {ends[0]}<&- {ends[1]}>&-',
             exe, *CHROMIUM_FLAGS, f'--user-data-dir={profile}'],
            pass_fds=ends, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE)
        for fd in ends:
            os.close(fd)
        self._buf = bytearray()
        self._id = 0
        self.events: list[dict] = []

    def _message(self, deadline: float) -> dict:
        while (end := self._buf.find(b'\0')) < 0:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError('no answer from Chromium')
            if select.select([self._r], [], [], left)[0]:
                chunk = os.read(self._r, 1 << 20)
                if not chunk:
                    raise RuntimeError('Chromium closed the DevTools pipe: '
                                       + self.stderr_tail())
                self._buf += chunk
        msg = bytes(self._buf[:end])
        del self._buf[:end + 1]
        return json.loads(msg)

    def call(self, method: str, session: str | None = None, timeout: float = 30.0,
             **params) -> dict:
        self._id += 1
        msg = {'id': self._id, 'method': method, 'params': params}
        if session:
            msg['sessionId'] = session
        data = json.dumps(msg).encode() + b'\0'
        while data:
            data = data[os.write(self._w, data):]
        deadline = time.monotonic() + timeout
        while True:
            m = self._message(deadline)
            if m.get('id') == self._id:
                if 'error' in m:
                    raise RuntimeError(f"{method}: {m['error'].get('message')}")
                return m.get('result', {})
            self.events.append(m)

    def wait_event(self, method: str, timeout: float) -> dict:
        deadline = time.monotonic() + timeout
        for m in self.events:  # it may have come while waiting for an answer
            if m.get('method') == method:
                return m
        while True:
            m = self._message(deadline)
            self.events.append(m)
            if m.get('method') == method:
                return m

    def stderr_tail(self) -> str:
        if self.proc.poll() is None or self.proc.stderr is None:
            return f'pid {self.proc.pid} still running'
        return ' '.join(self.proc.stderr.read().decode(errors='replace').split()[-40:])

    def close(self) -> None:
        try:
            self.call('Browser.close', timeout=5)
        except (RuntimeError, TimeoutError, OSError):
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for fd in (self._w, self._r):
            try:
                os.close(fd)
            except OSError:
                pass
        if self.proc.stderr is not None:
            self.proc.stderr.close()


def fcntl_dup(fd: int, lowest: int = 10) -> int:
    """`fd` moved to a number >= `lowest` (the original is closed)."""
    import fcntl
    new = fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, lowest)
    os.close(fd)
    return new


def _console_errors(events: list[dict]) -> list[str]:
    out = []
    for e in events:
        p = e.get('params', {})
        if e.get('method') == 'Runtime.consoleAPICalled' and p.get('type') in ('error',
                                                                               'assert'):
            out.append(' '.join(str(a.get('value', a.get('description', '')))
                                for a in p.get('args', [])))
        elif e.get('method') == 'Runtime.exceptionThrown':
            d = p.get('exceptionDetails', {})
            out.append((d.get('exception') or {}).get('description') or d.get('text', ''))
        elif e.get('method') == 'Log.entryAdded' and p['entry'].get('level') == 'error':
            out.append(f"{p['entry'].get('text', '')} {p['entry'].get('url', '')}".strip())
    return out


def browser_check(page: Path, screenshot: Path | None = None, timeout: float = 120.0,
                  width: int = 1280, max_height: int = 16000, probe: str | None = None,
                  draw_wait: float | None = None) -> dict:
    """Open `page` in headless Chromium with the network emulated offline and report
    console errors, requests that left the page, images that did not load and plots that were
    not drawn (each a list: all empty when `ok`); saves a PNG of the page's top `max_height`
    px to `screenshot`. `probe`, a JavaScript expression (a promise is awaited), runs once the
    plots are drawn; its value is result['probe']. `draw_wait`: how long to wait for the plots
    after the load event (default: `timeout`). Raises FileNotFoundError without Chromium."""
    exe = chromium()
    if exe is None:
        raise FileNotFoundError('chromium is not installed (apt-get install chromium)')
    page = Path(page).resolve()
    with tempfile.TemporaryDirectory(prefix='ftc-chromium-') as profile:
        dt = DevTools(exe, Path(profile))
        try:
            target = dt.call('Target.createTarget', url='about:blank')['targetId']
            s = dt.call('Target.attachToTarget', targetId=target, flatten=True)['sessionId']
            for domain in ('Runtime', 'Log', 'Page', 'Network'):
                dt.call(f'{domain}.enable', s)
            dt.call('Network.emulateNetworkConditions', s, offline=True, latency=0,
                    downloadThroughput=-1, uploadThroughput=-1)
            dt.call('Emulation.setDeviceMetricsOverride', s, width=width, height=900,
                    deviceScaleFactor=1, mobile=False)
            dt.call('Page.navigate', s, url=page.as_uri())
            dt.wait_event('Page.loadEventFired', timeout)
            deadline = time.monotonic() + (timeout if draw_wait is None else draw_wait)
            while True:
                state = dt.call('Runtime.evaluate', s, expression=PAGE_CHECK,
                                returnByValue=True)['result']['value']
                if state['ready'] or time.monotonic() > deadline:
                    break
                time.sleep(0.2)
            if screenshot is not None:
                shot = dt.call('Page.captureScreenshot', s, timeout=timeout, format='png',
                               captureBeyondViewport=True,
                               clip={'x': 0, 'y': 0, 'width': width, 'scale': 1,
                                     'height': max(1, min(state['height'], max_height))})
                Path(screenshot).write_bytes(base64.b64decode(shot['data']))
            probed = None  # after the screenshot: it shows the page as it opens
            if probe is not None:
                probed = dt.call('Runtime.evaluate', s, expression=probe, awaitPromise=True,
                                 returnByValue=True)['result'].get('value')
            time.sleep(0.2)  # late console messages
            dt.call('Runtime.evaluate', s, expression='0')
        finally:
            dt.close()
    requests = [e['params']['request']['url'] for e in dt.events
                if e.get('method') == 'Network.requestWillBeSent']
    result = {'console_errors': _console_errors(dt.events),
              'external_requests': [u for u in requests if not u.startswith(LOCAL_SCHEMES)],
              'broken_images': state['broken_images'], 'empty_plots': state['empty_plots'],
              'images': state['images'], 'plots': state['plots'], 'probe': probed,
              'screenshot': str(screenshot) if screenshot is not None else None}
    result['ok'] = not any(result[k] for k in ('console_errors', 'external_requests',
                                               'broken_images', 'empty_plots'))
    return result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='python -m ftc_analysis.report_html',
                                 description=__doc__.split('\n\n')[0])
    ap.add_argument('page', help='report.html written by ftc-report')
    ap.add_argument('--screenshot', help='PNG to write (default: report.png beside the page)')
    args = ap.parse_args(argv)
    page = Path(args.page)
    if not page.is_file():
        print(f'{ap.prog}: {page}: no such file', file=sys.stderr)
        return 1
    try:
        result = browser_check(page, Path(args.screenshot) if args.screenshot
                               else page.with_name('report.png'))
    except FileNotFoundError as exc:
        print(f'{ap.prog}: {exc}', file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2))
    return 0 if result['ok'] else 1


if __name__ == '__main__':
    raise SystemExit(main())
