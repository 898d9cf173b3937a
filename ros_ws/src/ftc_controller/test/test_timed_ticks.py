"""Wall-clock ticks with timed commands: one command per command instant (pure)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings, strategies as st

from ftc_controller.runtime import ControllerRuntime

RATE, PERIOD_NS = 500.0, 2_000_000


def _k(t_act: float) -> int:
    """The index k of the command instant k / RATE + offset (offset: one physics step)."""
    return int(np.floor(t_act * RATE + 1e-6))


def _instants(arrivals_ns, timed: bool) -> list[float]:
    """The act instants [s] of the commands a controller issues for ticks at `arrivals_ns`
    (a sample arriving with each), in order."""
    ctl = ControllerRuntime.from_overrides(
        control_rate=RATE, command_grid=True, command_transit=0.003, timed_commands=timed,
        delay_compensation='none', time_origin=0.0)
    out = []
    for now_ns in arrivals_ns:
        ctl.on_sample(now_ns, np.zeros(4), np.zeros(2), now_ns * 1e-9)
        t_ns = ctl.wall_tick_ns(now_ns)
        if t_ns is None:
            continue
        tick = ctl.tick(t_ns * 1e-9, now_ns * 1e-9, t_ns)
        assert tick.u is not None, tick.reason
        out.append(tick.tick.t_act)
    return out


@settings(max_examples=60, deadline=None)
@given(st.lists(st.integers(-900_000, 900_000), min_size=20, max_size=200))
@example([0] * 17 + [-1, 0, 0])  # found: 0.044 + 0.003 - 0.001 lands past 23 periods
def test_every_instant_gets_one_command_when_ticks_jitter(jitter_ns):
    """Ticks one period apart on average, each jittered by up to 0.9 ms (the samples' arrival):
    timed, no two commands share an instant (none is replaced unseen), and every instant
    that an untimed controller commands is commanded too."""
    arrivals = [10_000_000 + k * PERIOD_NS + j for k, j in enumerate(jitter_ns)]
    arrivals = sorted(arrivals)
    timed, untimed = _instants(arrivals, True), _instants(arrivals, False)
    ks = [_k(v) for v in timed]
    assert all(b > a for a, b in zip(ks, ks[1:])), ks  # strictly one instant after another
    assert {_k(v) for v in untimed} <= set(ks)


def test_an_early_tick_commands_the_next_instant_instead_of_replacing():
    # ticks at 10.5 and 11.9 ms both make the instant 15 ms (3 ms transit) and none 17 ms:
    # untimed, the second replaces the first and 17 ms keeps the command of 15 ms
    arrivals = [10_000_000, 10_500_000, 11_900_000, 16_000_000]
    untimed = [_k(v) for v in _instants(arrivals, False)]
    timed = [_k(v) for v in _instants(arrivals, True)]
    assert len(set(untimed)) == 3 and len(untimed) == 4
    assert timed == sorted(set(timed)) and len(timed) == 4
    assert set(timed) - set(untimed)  # the instant the untimed controller left without


def test_timed_commands_need_the_grid():
    with pytest.raises(ValueError, match='timed_commands needs command_grid'):
        ControllerRuntime.from_overrides(timed_commands=True, command_grid=False)
