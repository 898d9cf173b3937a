"""Progress with elapsed time and ETA for the long commands (ftc-run, ftc-sim, ftc-report).

On a terminal: a tqdm bar, one per `position`, so several lanes can run at once. Anywhere else
(a CI log, a captured pipe): plain lines, at most one per `every` of the total (default 10 %)
and one at the end, e.g.

    case3_pdsmc: 42.0 / 100 s (42 %, 12 s elapsed, ETA 17 s)

ROS-free. tqdm is imported only for a terminal, so plain mode needs nothing beyond the stdlib.
"""
from __future__ import annotations

import math
import sys
import threading
import time
from typing import Callable, TextIO

# plain lines from several lanes (threads) are written whole, one at a time; the same lock
# guards _OPEN
_LOCK = threading.Lock()
_OPEN: list[Progress] = []  # the terminal bars now drawn, for write_line


def format_duration(seconds: float) -> str:
    """A duration [s] as '12 s', '2 min 05 s' or '1 h 02 min' (whole seconds)."""
    s = max(int(round(seconds)), 0)
    if s < 100:
        return f'{s} s'
    if s < 3600:
        return f'{s // 60} min {s % 60:02d} s'
    return f'{s // 3600} h {s % 3600 // 60:02d} min'


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):  # no isatty, or a closed stream
        return False


def _amount(value: float) -> str:
    # a count of whole things stays whole; a measured amount (plant time, fractional runs)
    # gets one decimal
    return str(value) if isinstance(value, int) else f'{value:.1f}'


class Progress:
    """Progress of one task of `total` (in `unit`, e.g. 's' of plant time or 'runs').

    position: the terminal row of this bar (0 = first) when several run at once.
    stream: where it is drawn (default sys.stderr); tty: draw a bar (True) or print plain
    lines (False); None = stream.isatty(). every: fraction of total between plain lines.
    clock: the time source [s] for elapsed time and ETA in plain lines.
    """

    def __init__(self, label: str, total: float, unit: str = '', position: int = 0,
                 stream: TextIO | None = None, tty: bool | None = None, every: float = 0.1,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not every > 0.0:
            raise ValueError(f'every must be > 0, got {every!r}')
        self.label, self.total, self.unit = label, total, unit
        self.stream = sys.stderr if stream is None else stream
        self.tty = _isatty(self.stream) if tty is None else bool(tty)
        self.every = every
        self.done: float = 0.0 if isinstance(total, float) else 0  # shown like the total
        self.note = ''
        self.closed = False
        self._clock = clock
        self._t0 = clock()
        self._step = 0               # plain: the last `every` step a line was printed for
        self._line_done: float | None = None  # plain: `done` of the last line printed
        self._bar = self._make_bar(position) if self.tty else None

    # --- terminal ---------------------------------------------------------------------------

    def _make_bar(self, position: int):
        from tqdm import tqdm
        unit = f' {self.unit}' if self.unit else ''
        # literal text inside bar_format must not read as a format field
        literal = f'/{self.total:g}{unit}'.replace('{', '{{').replace('}', '}}')
        bar = tqdm(total=self.total, desc=self.label, position=position, file=self.stream,
                   leave=False, dynamic_ncols=True, disable=False, unit=self.unit or 'it',
                   bar_format='{desc}: {percentage:3.0f}%|{bar}| {n:.1f}' + literal
                   + ' [{elapsed}, ETA {remaining}{postfix}]')
        with _LOCK:
            _OPEN.append(self)
        return bar

    def _end_bar(self) -> None:
        bar = self._bar
        with _LOCK:
            _OPEN.remove(self)
        bar.set_postfix_str(self.note, refresh=False)
        bar.n = self.done
        text = str(bar)
        # clear this bar's row and write its last state above the bars still running, so
        # lanes that finish in any order leave a clean log and keep their rows
        bar.close()
        bar.write(text, file=self.stream)
        self.stream.flush()

    # --- plain ------------------------------------------------------------------------------

    def fraction(self) -> float:
        """How far along, 0 to 1."""
        if self.total <= 0:
            return 1.0
        return min(max(self.done / self.total, 0.0), 1.0)

    def line(self) -> str:
        """The plain line for the progress as it stands, with the note after a ';'."""
        elapsed = max(self._clock() - self._t0, 0.0)
        frac = self.fraction()
        if frac >= 1.0:
            eta = format_duration(0.0)
        elif self.done > 0 and elapsed > 0.0:
            # from the mean rate so far: the rest takes as long per unit as what is done
            eta = format_duration(elapsed * (self.total - self.done) / self.done)
        else:
            eta = '?'
        unit = f' {self.unit}' if self.unit else ''
        # floor: '100 %' only when it is all done (within float noise, as for the steps)
        text = (f'{self.label}: {_amount(self.done)} / {self.total:g}{unit} '
                f'({math.floor(100.0 * frac + 1e-6):.0f} %, {format_duration(elapsed)} '
                f'elapsed, ETA {eta})')
        return f'{text}; {self.note}' if self.note else text

    def _print_line(self) -> None:
        text = self.line()
        self._line_done = self.done
        with _LOCK:
            self.stream.write(text + '\n')
            self.stream.flush()

    def _at_end_printed(self) -> bool:
        return (self._line_done is not None
                and (self.total <= 0 or self._line_done >= self.total))

    # --- both -------------------------------------------------------------------------------

    def update_to(self, done: float, note: str = '') -> None:
        """Progress is now `done` (in unit, 0 to total); `note` is shown after it."""
        if self.closed:
            return
        self.done, self.note = done, note
        if self._bar is not None:
            self._bar.set_postfix_str(note, refresh=False)
            self._bar.update(done - self._bar.n)  # tqdm redraws at most every 0.1 s
            return
        # the tolerance: a plant that steps by 1 ms in floating point reports 9.999999999 s
        # for 10 s, which is on the 10 % step
        step = math.floor(self.fraction() / self.every + 1e-6)
        if self._line_done is not None and done < self._line_done:
            # counted back (a respawned plant starts its time over): lines resume from here
            self._step, self._line_done = step, done
            return
        if step > self._step or (self.fraction() >= 1.0 and not self._at_end_printed()):
            self._step = step
            self._print_line()

    def close(self, note: str = '', done: float | None = None) -> None:
        """End it: `done` (default: as it stands) and `note` (e.g. the final status) on its
        last line. Plain: that line is printed unless the last one printed was at 100 %."""
        if done is not None:
            self.done = done
        if note:
            self.note = note
        self._finish(final_line=True)

    def _finish(self, final_line: bool) -> None:
        if self.closed:
            return
        self.closed = True
        if self._bar is not None:
            self._end_bar()
        elif final_line and not self._at_end_printed():
            self._print_line()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # after an error, a plain log gets no final line: the error message is the last word
        # (ftc-report's one-line errors stay one line); a terminal bar still ends cleanly
        self._finish(final_line=exc_type is None)


def write_line(text: str, stream: TextIO | None = None) -> None:
    """Print one line to `stream` (default sys.stdout) without breaking the bars drawn there:
    on a terminal above them, elsewhere whole (never mixed with a line from another lane)."""
    stream = sys.stdout if stream is None else stream
    with _LOCK:
        bars = [p._bar for p in _OPEN if p.stream is stream]
    if bars:
        bars[0].write(text, file=stream)  # tqdm clears its bars, writes, draws them again
        stream.flush()
        return
    with _LOCK:
        stream.write(text + '\n')
        stream.flush()
