"""The relay's whole behaviour, ROS-free: the delay line, the reference time of a message,
and its part of the lockstep protocol (ftc_common.lockstep): the sample stamped t_k is the
plant's tick t_k (the plant publishes one with every /clock), so on it release what is due at
t_k and say which stamp is the newest out.

Messages are opaque serialized bytes; times float seconds, stamps int nanoseconds.
"""
from __future__ import annotations

from dataclasses import dataclass

from ftc_common.cdr import header_stamp as cdr_header

from .delay_line import DelayLine, DelayLineError, default_max_queue, validate_delay_model

LIVE = ('delay', 'jitter', 'drop_probability')


def cdr_header_stamp(data: bytes) -> float:
    """Seconds of the header stamp of a CDR-serialized message."""
    sec, nanosec = cdr_header(data)
    return sec + nanosec * 1e-9


@dataclass
class Ready:
    tick_ns: int
    released_through_ns: int   # newest stamp released so far; < 0: none yet


class RelayRuntime:
    def __init__(self, params: dict) -> None:
        p = params
        self.reference = p['reference_time']
        self.lockstep = p['lockstep']
        if self.lockstep and self.reference != 'header_stamp':
            raise ValueError('lockstep needs reference_time: header_stamp')
        max_queue = p['max_queue'] or default_max_queue(p['delay'], p['jitter'],
                                                        p['expected_rate'])
        try:
            self.line = DelayLine(delay=p['delay'], jitter=p['jitter'],
                                  drop_probability=p['drop_probability'],
                                  preserve_order=p['preserve_order'], max_queue=max_queue,
                                  seed=p['seed'])
        except DelayLineError as exc:
            raise ValueError(str(exc)) from exc
        self.bad_messages = 0
        self.newest_in_ns = -1
        self.released_through_ns = -1
        self._pending_tick_ns = None

    def check_change(self, name: str, value) -> str | None:
        """The reason a run-time change of a live parameter is refused, or None."""
        values = {n: getattr(self.line, n) for n in LIVE}
        values[name] = value
        try:
            validate_delay_model(values['delay'], values['jitter'],
                                 values['drop_probability'], self.line.max_queue)
        except DelayLineError as exc:
            return str(exc)
        return None

    def set_live(self, name: str, value) -> None:
        setattr(self.line, name, value)

    # -- data path ----------------------------------------------------------------------
    def push(self, data: bytes, now: float) -> float | None:
        """Queue a message that arrived at `now` [s]; returns its release time, or None if it
        was dropped (by the model, or as a message without a readable header stamp)."""
        if self.reference == 'header_stamp':
            try:
                sec, nanosec = cdr_header(data)
            except ValueError:
                self.bad_messages += 1
                return None
            t = sec + nanosec * 1e-9
            stamp_ns = sec * 1_000_000_000 + nanosec
            if self.lockstep and stamp_ns > self.newest_in_ns:
                self._pending_tick_ns = stamp_ns
            self.newest_in_ns = max(self.newest_in_ns, stamp_ns)
            item = (stamp_ns, data) if self.lockstep else data
        else:
            t, item = now, data
        return self.line.push(item, t)

    def pop_due(self, now: float) -> list[bytes]:
        return self.line.pop_due(now)

    # -- lockstep -----------------------------------------------------------------------
    def lockstep_step(self) -> tuple[list[bytes], Ready | None]:
        """What to publish now: after a sample that opens a tick (stamped later than any
        before it), the messages due at that tick and its ready(k); nothing stamped later can
        be due at the tick. ([], None) otherwise."""
        t = self._pending_tick_ns
        if t is None:
            return [], None
        self._pending_tick_ns = None
        out = []
        for stamp_ns, data in self.line.pop_due(t * 1e-9):
            self.released_through_ns = stamp_ns
            out.append(data)
        return out, Ready(t, self.released_through_ns)

    def health(self) -> tuple[int, str, dict]:
        c = self.line.counters
        dropped = c.dropped_by_bound + c.cleared_by_time_reset + self.bad_messages
        return (1 if dropped else 0,
                'messages lost outside the delay model' if dropped else 'relaying', {
                    'delay': self.line.delay, 'jitter': self.line.jitter,
                    'drop_probability': self.line.drop_probability,
                    'received': c.received, 'released': c.released,
                    'dropped_by_model': c.dropped_by_model,
                    'dropped_by_bound': c.dropped_by_bound,
                    'cleared_by_time_reset': c.cleared_by_time_reset,
                    'time_resets': c.time_resets, 'bad_messages': self.bad_messages,
                    'release_late_min_s': c.release_late_min if c.released else 0.0,
                    'release_late_max_s': c.release_late_max if c.released else 0.0,
                    'queue_length': len(self.line), 'lockstep': self.lockstep})
