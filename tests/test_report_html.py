"""report.html from a real recorded run (a 3 s lockstep ftc-run): self-contained (figures and
plotly.js inlined, nothing fetched), the same tables as report.md, and opened in headless
Chromium with the network off: no console errors, every image loaded, every plot drawn, and a
screenshot (report.png beside it). The browser check is shown to fail on a broken page."""
from __future__ import annotations

import html
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from ftc_analysis.report import build
from ftc_analysis.report_html import browser_check, chromium, decimate
from ftc_common.testing import node_executable

# lockstep results do not depend on the executor; the events one is 1.6x faster here
LOCKSTEP_ENV = {**os.environ, 'FTC_EXECUTOR': 'events'}

# fault case 1 from t = 1 s (13.5 N m), PDSMC with the predictor at td = 0.5 s compensating the
# certified observer's estimate: a fault jump in 3 s, and the paper's Figure 1 matches it
SCENARIO = {
    'name': 'short_html', 'duration': 3.0,
    'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
    'plant': {'fault_case': 1, 'fault_time_shift': -29.0},
    'network': {'delay': 0.5},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
    'fault_estimate': 'observer', 'observer': {'design': 'certified', 'jump_detection': True},
}

NO_CHROMIUM = 'chromium is not installed (apt-get install chromium; scripts/setup.sh does it)'


@pytest.fixture(scope='module')
def report(tmp_path_factory) -> Path:
    """The report directory of one short run; the report code runs in-process (the run's own
    ftc-report is skipped: it is the installed one)."""
    base = tmp_path_factory.mktemp('report_html')
    scenario = base / 'short_html.yaml'
    scenario.write_text(yaml.safe_dump(SCENARIO))
    run = base / 'run'
    r = subprocess.run([node_executable('ftc_bringup', 'ftc-run'), str(scenario), '--out',
                        str(run), '--no-report'], capture_output=True, text=True,
                       env=LOCKSTEP_ENV, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    out = base / 'report'
    build(run, out)
    return out


def test_decimation_keeps_the_extremes():
    """A one-sample spike and a jump survive; gaps (no command) are left out."""
    t = np.arange(100_000) * 1e-3
    y = np.where(t >= 50.0, 18.0, 0.0) + np.sin(t)
    y[12_345] = 100.0
    y[:10] = np.nan
    td, yd = decimate(t, y, 3000)
    assert len(td) <= 3000 and np.all(np.diff(td) > 0)
    assert yd.max() == 100.0 and td[yd.argmax()] == t[12_345]
    assert yd.min() == np.nanmin(y) and np.all(np.isfinite(yd))
    assert np.any((td >= 49.9) & (td < 50.0) & (yd < 1)) and np.any((td >= 50.0) & (yd > 17))
    assert np.array_equal(decimate(t[:500], y[:500], 3000)[0], t[10:500])


def _without_plotlyjs(text: str) -> str:
    from plotly.offline import get_plotlyjs
    js = get_plotlyjs()
    assert text.count(js) == 1  # inlined once, not per plot
    return text.replace(js, '')


def test_page_is_self_contained_with_the_tables_of_report_md(report):
    text = (report / 'report.html').read_text(encoding='utf-8')
    page = _without_plotlyjs(text)
    # nothing to fetch: no links out, no scripts or styles by URL, every image a data URI
    # (plotly.js itself names map-tile servers that only map traces would use)
    assert not re.search(r'https?://', page), re.search(r'.{0,60}https?://.{0,60}', page)
    assert not re.search(r'<(script|link|iframe)[^>]*\b(src|href)=', page)
    srcs = re.findall(r'<img[^>]*\ssrc="([^"]*)"', page)
    assert srcs and all(s.startswith('data:image/png;base64,') for s in srcs)
    assert len(srcs) == len(list((report / 'figures').glob('*.png')))
    assert page.count('class="plotly-graph-div"') == 1  # one run, one plot
    # every table row of report.md, cell by cell, in the page
    md = (report / 'report.md').read_text()
    rows = [line for line in md.splitlines() if line.startswith('| ')]
    assert len(rows) >= 6  # the headers of four tables and at least the run's rows
    for line in rows:
        cells = [c.strip() for c in line.strip().strip('|').split('|')]
        tag = 'th' if f'<th>{html.escape(cells[0], quote=False)}</th>' in page else 'td'
        want = ''.join(f'<{tag}>{html.escape(c, quote=False)}</{tag}>' for c in cells)
        assert want in page, line
    assert 'short_html' in page and '<h2>Fault estimation</h2>' in page


@pytest.mark.skipif(chromium() is None, reason=NO_CHROMIUM)
def test_page_opens_offline_in_chromium(report):
    shot = report / 'report.png'
    # zoom the bottom row on the fault's onset (t = 1 s): every row follows
    zoom = """(async () => {
      const d = document.querySelector('.plotly-graph-div');
      await Plotly.relayout(d, {'xaxis4.range': [0.9, 1.2]});
      return [1, 2, 3, 4].map(i => d._fullLayout['xaxis' + (i > 1 ? i : '')].range);
    })()"""
    result = browser_check(report / 'report.html', shot, probe=zoom)
    assert result['ok'], result
    assert result['probe'] == [[0.9, 1.2]] * 4
    assert result['plots'] == 1
    assert result['images'] == len(list((report / 'figures').glob('*.png'))) >= 4
    assert shot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and shot.stat().st_size > 50_000
    print(f'\nreport.html screenshot: {shot}')


@pytest.mark.skipif(chromium() is None, reason=NO_CHROMIUM)
def test_the_browser_check_fails_on_a_broken_page(report, tmp_path):
    """A corrupt figure, a script error, a request out and a plot that never draws: each one
    is reported."""
    text = (report / 'report.html').read_text(encoding='utf-8')
    # the first figure's PNG replaced by 3 bytes that do not decode
    text, n = re.subn(r'(<img[^>]*src="data:image/png;base64,)[^"]+', r'\1AAAA', text, count=1)
    assert n == 1
    text = text.replace('</body>', '<img alt="remote" src="http://127.0.0.1:9/x.png">'
                        '<div class="plotly-graph-div" id="dead"></div>'
                        '<script>throw new Error("boom")</script></body>')
    broken = tmp_path / 'report.html'
    broken.write_text(text, encoding='utf-8')
    result = browser_check(broken, None, draw_wait=3)  # the dead plot never draws
    assert not result['ok']
    assert len(result['broken_images']) == 2 and 'remote' in result['broken_images']
    assert result['external_requests'] == ['http://127.0.0.1:9/x.png']
    assert any('boom' in e for e in result['console_errors'])
    assert result['empty_plots'] == ['dead']
