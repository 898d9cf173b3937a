"""The observer's whole behaviour, ROS-free: the observer built from its parameters (the
gains from `gains_source`), input hygiene, and its health. observer_node and ftc-sim both use
it. Times are float seconds."""
from __future__ import annotations

import math

import numpy as np

from manip_model import ModelError, TwoLinkArm

from .lmi import DesignError, LMIInputs, design
from .observer import FAULT_DETECTED, SATURATED, FaultObserver, ObserverGains


def build_observer(p: dict, arm: TwoLinkArm | None = None) -> FaultObserver:
    """The adaptive observer (5) + (10) of a resolved parameter set (fault_observer.params)."""
    arm = arm or TwoLinkArm()
    N = np.reshape(p['fault_distribution'], (2, -1))
    source, gamma_a = p['gains_source'], p['gamma_a']
    try:
        if source == 'paper':
            gains = ObserverGains(gamma_a=gamma_a)
        elif source == 'lmi':
            d = design(LMIInputs.for_arm(arm, N, gamma=p['lmi_gamma']))
            gains = ObserverGains(L=d.L, Ra=d.Ra, gamma_a=gamma_a)
        else:
            from .design_gains import load_gains
            L, Ra = load_gains(source)
            gains = ObserverGains(L=L, Ra=Ra, gamma_a=gamma_a)
        return FaultObserver(arm, N, gains, fmax=p['fmax'], threshold=p['detection_threshold'],
                             hold_time=p['detection_hold_time'], max_substep=p['max_substep'],
                             input_step=p['input_step'])
    except (ModelError, DesignError, ValueError) as exc:
        raise ValueError(f'invalid observer parameter: {exc}') from exc


class ObserverRuntime:
    def __init__(self, p: dict) -> None:
        self.params = p
        self.observer = build_observer(p)
        self.N = self.observer.N
        self.counters = {'samples': 0, 'dropped': 0, 'last_drop_reason': ''}
        self._last_stamp = -math.inf

    def drop(self, reason: str) -> str:
        self.counters['dropped'] += 1
        self.counters['last_drop_reason'] = reason
        return reason

    def on_sample(self, t: float, x: np.ndarray, u: np.ndarray) -> str:
        """Integrate up to the sample at t [s]; returns '' or the reason it was dropped."""
        if t <= self._last_stamp:
            return self.drop('stamp not after the previous one')
        self._last_stamp = t
        self.observer.update(t, x[:2], u)
        self.counters['samples'] += 1
        return ''

    def health(self) -> tuple[int, str, dict]:
        o, det = self.observer, self.observer.detection
        level = 1 if det.status in (FAULT_DETECTED, SATURATED) or self.counters['dropped'] \
            else 0
        return level, det.status, {
            **self.counters, 'status': det.status,
            'fault_onset': '' if det.onset is None else f'{det.onset:.6f}',
            'f_hat': ' '.join(f'{v:.4f}' for v in o.f_hat),
            'residual': ' '.join(f'{v:.3e}' for v in o.residual),
            'resets': o.resets, 'gaps': o.gaps, 'gains_source': self.params['gains_source']}
