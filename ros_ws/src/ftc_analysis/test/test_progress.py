"""ftc_analysis.progress: plain lines for logs (how many, when, ETA), a tqdm bar on a terminal."""
from __future__ import annotations

import io
import threading

import pytest

from ftc_analysis.progress import Progress, format_duration, write_line


class FakeClock:
    """A clock [s] the test moves by hand."""

    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def plain(total: float = 100.0, unit: str = 's', **kw) -> tuple[Progress, io.StringIO]:
    out = io.StringIO()
    return Progress('case3_pdsmc', total, unit, stream=out, tty=False, **kw), out


def lines(out: io.StringIO) -> list[str]:
    return out.getvalue().splitlines()


def test_plain_one_line_per_tenth_and_one_at_the_end():
    p, out = plain()
    for done in range(0, 101):  # every 1 s of 100 s: 10 steps of 10 %
        p.update_to(float(done))
    assert len(lines(out)) == 10
    p.close()  # the last line printed was at 100 %: nothing more
    got = lines(out)
    assert len(got) == 10
    assert [g.split(' / ')[0] for g in got] == [f'case3_pdsmc: {10.0 * k:.1f}'
                                                 for k in range(1, 11)]
    assert sum('(100 %' in g for g in got) == 1


def test_plain_never_more_than_one_line_per_step():
    p, out = plain()
    # a jump over several steps prints once; updates inside a step print nothing
    for done in (0.0, 5.0, 35.0, 36.0, 39.9, 40.0, 99.0):
        p.update_to(done)
    got = lines(out)
    assert [g.split(' / ')[0] for g in got] == ['case3_pdsmc: 35.0', 'case3_pdsmc: 40.0',
                                                 'case3_pdsmc: 99.0']
    p.close('completed', done=100.0)
    got = lines(out)
    assert len(got) == 4 and got[-1].startswith('case3_pdsmc: 100.0 / 100 s (100 %')
    assert got[-1].endswith('; completed')


def test_plain_final_line_once_when_it_ends_early():
    p, out = plain()
    for done in (10.0, 20.0, 42.0):
        p.update_to(done)
    p.close('safety stop')
    p.close('again')  # a second close prints nothing
    got = lines(out)
    assert len(got) == 4
    assert got[-1].startswith('case3_pdsmc: 42.0 / 100 s (42 %') and got[-1].endswith(
        '; safety stop')


def test_plain_eta_for_a_constant_rate():
    clock = FakeClock()
    p, out = plain(clock=clock)
    clock.t += 12.0
    p.update_to(0.0)  # no progress yet: no line
    assert lines(out) == []
    # 2.5 s of plant time per s of wall: 40 s at 16 s, the other 60 s take 24 s
    clock.t += 4.0
    p.update_to(40.0, 'running')
    assert lines(out) == ['case3_pdsmc: 40.0 / 100 s (40 %, 16 s elapsed, ETA 24 s); running']
    clock.t += 24.0
    p.update_to(100.0)
    assert lines(out)[-1] == 'case3_pdsmc: 100.0 / 100 s (100 %, 40 s elapsed, ETA 0 s)'


def test_plain_eta_unknown_before_any_progress():
    clock = FakeClock()
    p, out = plain(clock=clock)
    clock.t += 5.0
    p.close('interrupted')
    assert lines(out) == ['case3_pdsmc: 0.0 / 100 s (0 %, 5 s elapsed, ETA ?); interrupted']


def test_plain_float_noise_is_on_the_step():
    p, out = plain()
    p.update_to(0.1 * 99.999999999)  # a plant's 10 s after 10000 steps of 1 ms
    p.update_to(19.9)
    assert len(lines(out)) == 1 and '(10 %' in lines(out)[0]


def test_plain_whole_counts_and_configurable_step():
    p, out = plain(total=8, unit='runs', every=0.25)
    for k in range(1, 9):
        p.update_to(k, f'run {k}')
    # 25 % steps: 2, 4, 6, 8 runs
    assert [g.split(' (')[0] for g in lines(out)] == [f'case3_pdsmc: {k} / 8 runs'
                                                      for k in (2, 4, 6, 8)]
    with pytest.raises(ValueError):
        plain(every=0.0)


def test_plain_counting_back_resumes():
    p, out = plain()
    p.update_to(50.0)
    p.update_to(0.0)   # a respawned plant starts over
    p.update_to(5.0)
    p.update_to(10.0)
    assert [g.split(' / ')[0] for g in lines(out)] == ['case3_pdsmc: 50.0', 'case3_pdsmc: 10.0']


def test_context_manager_final_line_only_without_error():
    out = io.StringIO()
    with Progress('ok', 4, 'runs', stream=out, tty=False) as p:
        p.update_to(1)
        p.update_to(2, 'stopped early')
    # the 25 % and 50 % lines, then the final one (not at 100 %: printed)
    got = lines(out)
    assert len(got) == 3 and got[1].startswith('ok: 2 / 4 runs (50 %')
    assert got[2].startswith('ok: 2 / 4 runs (50 %') and got[2].endswith('; stopped early')
    out = io.StringIO()
    with pytest.raises(RuntimeError):
        with Progress('bad', 4, 'runs', stream=out, tty=False) as p:
            raise RuntimeError('corrupt bag')
    assert out.getvalue() == ''  # the error message stays the only line


def test_zero_total_is_complete():
    p, out = plain(total=0, unit='runs')
    p.close()
    assert lines(out)[0].startswith('case3_pdsmc: 0 / 0 runs (100 %')


def test_tty_is_the_stream_default():
    assert Progress('x', 1, stream=io.StringIO()).tty is False


def test_tty_bar_shows_elapsed_and_eta():
    out = io.StringIO()
    p = Progress('case3_pdsmc', 100.0, 's', stream=out, tty=True)
    p.update_to(42.0, 'running')
    write_line('a log line', out)
    p.close('completed', done=100.0)
    text = out.getvalue()
    assert '[00:00, ETA ?]' in text  # drawn at 0 before any progress: elapsed, no ETA
    assert 'a log line\n' in text
    last = text.rsplit('\r', 1)[-1]
    assert last.startswith('case3_pdsmc: 100%') and '[00:00, ETA 00:00' in last
    assert last.rstrip().endswith('completed]')


def test_tty_bars_from_several_threads():
    out = io.StringIO()

    def lane(k: int) -> None:
        with Progress(f'lane{k}', 50, 'runs', position=k, stream=out, tty=True) as p:
            for i in range(51):
                p.update_to(i)
            write_line(f'lane{k} done', out)

    threads = [threading.Thread(target=lane, args=(k,)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    text = out.getvalue()
    for k in range(3):
        assert f'lane{k} done\n' in text and f'lane{k}: 100%' in text


def test_write_line_plain():
    out = io.StringIO()
    write_line('[1/2] case1: 100 s of plant time', out)
    assert out.getvalue() == '[1/2] case1: 100 s of plant time\n'


def test_format_duration():
    assert [format_duration(s) for s in (0.4, 17.0, 99.4, 125.0, 3725.0)] == [
        '0 s', '17 s', '99 s', '2 min 05 s', '1 h 02 min']
