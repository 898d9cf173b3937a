"""The observer's whole behaviour, ROS-free: the observer built from its parameters (the
gains from `gains_source`), input hygiene, and its health. observer_node and ftc-sim both use
it. Times are float seconds."""
from __future__ import annotations

import functools
import math

import numpy as np

from ftc_common.model_arm import model_arm
from manip_model import ModelError, TwoLinkArm

from .jump_detector import INN_SIZE, N_FLAGS, WINDOW_ROW
from .lmi import DesignError, LMIInputs, design
from .observer import FAULT_DETECTED, SATURATED, FaultObserver, ObserverGains
from .plugin import PluginError

# samples dropped with none taken, after which the observer says why, once, as an error
ALL_DROPPED_AFTER = 20
MAX_DIAGNOSES = 1000  # the step diagnoses kept (counted beyond)


@functools.lru_cache(maxsize=8)
def _certified_design(arm: TwoLinkArm, N: tuple, alpha: float, bandwidth: float,
                      substep: float):
    """The certified design (a few LMIs at the q2 vertices, ~5 s with cvxpy's import), from
    the design store (fault_observer.design_cache) when it holds it: once per machine."""
    from .certified import CertifiedSpec
    from .design_cache import stored_design
    spec = CertifiedSpec(alpha=alpha, bandwidth=bandwidth, substep=substep)
    return spec, stored_design(arm, np.reshape(N, (2, -1)), spec)


def build_observer(p: dict, arm: TwoLinkArm | None = None):
    """The observer of a resolved parameter set (fault_observer.params): the paper's adaptive
    observer (5) + (10), the certified extended-state one, or a design of another package."""
    from .registry import PLUGIN_DESIGNS
    arm = arm or TwoLinkArm()
    N = np.reshape(p['fault_distribution'], (2, -1))
    source, gamma_a = p['gains_source'], p['gamma_a']
    try:
        if p['design'] in PLUGIN_DESIGNS:
            cls = PLUGIN_DESIGNS[p['design']]
            own = {q.name: p[f"{p['design']}.{q.name}"] for q in cls.PARAMS}
            return cls(arm, N, fmax=p['fmax'], threshold=p['detection_threshold'],
                       hold_time=p['detection_hold_time'], max_substep=p['max_substep'],
                       input_step=p['input_step'], **own)
        if p['design'] == 'certified':
            from .certified import certify_gains
            from .certified_observer import CertifiedFaultObserver
            spec, d = _certified_design(arm, tuple(N.ravel()), p['certified_alpha'],
                                        p['certified_bandwidth'], p['max_substep'])
            gains = d.gains
            if p['gain_scale'] != 1.0:
                gains = gains.scaled(p['gain_scale'])
                certify_gains(gains, spec.alpha, arm, N, spec.substep, spec.segments)
            return CertifiedFaultObserver(gains, arm, N, fmax=p['fmax'],
                                          threshold=p['detection_threshold'],
                                          hold_time=p['detection_hold_time'],
                                          max_substep=spec.substep, input_step=p['input_step'])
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


def set_arm(holder, arm: TwoLinkArm) -> None:
    """The model of an observer (or its innovation) from now on: its `arm`, and the params
    array its compiled steps read (in place: the kernels' arguments are that array)."""
    holder.arm = arm
    if getattr(holder, '_p', None) is not None:
        holder._p[:] = arm.params


class ObserverRuntime:
    def __init__(self, p: dict) -> None:
        self.params = p
        self.observer = build_observer(p, model_arm(p))  # the model it holds
        self.N = self.observer.N
        self.certified = p['design'] == 'certified'
        # update(t, q, u, dq): the measured velocity too (the paper's observer: positions only)
        self._with_velocity = p['design'] != 'adaptive'
        self.counters = {'samples': 0, 'dropped': 0, 'last_drop_reason': '', 'jumps': 0,
                         'plugin_errors': 0, 'last_plugin_error': ''}
        self._last_stamp = -math.inf
        self.innovation = self.detector = None
        self._detection_args = None
        if p['jump_detection']:
            self.__init_detection()
        self.identifier = self.theta = None
        if p['learn_model']:
            from manip_model.identification import Identifier, base_parameters

            from .params import identifier_settings
            arm = self.observer.arm
            self.identifier = Identifier(base_parameters(arm), self.N, arm.g,
                                         arm.coulomb_velocity, identifier_settings(p),
                                         input_step=p['input_step'])
            self.theta, self.theta_std = self.identifier.theta, self.identifier.theta_std
            self._model = arm  # the model the learned arm must stay near (arm_near)
            self.counters.update(models_refused=0, last_model_refused='', model_changes=0,
                                 faults_diagnosed=0, steps_undecided=0, last_undecided='',
                                 gates_in_test=0)
            # a step of what the model leaves unexplained: a fault or a payload?
            # (fault_observer.model_change), one test at a time, the diagnoses in order
            from .params import step_settings
            self._step_settings = step_settings(p)
            self._step_test = self._step_base = None
            self.diagnoses: list = []

    def __init_detection(self) -> None:
        from .jump_detector import JumpDetector, MomentumInnovation
        p = self.params
        self.innovation = MomentumInnovation(self.observer.arm, self.N,
                                             input_step=p['input_step'])
        self.detector = JumpDetector(self.N.shape[1], jump_min=p['jump_min'],
                                     window=p['jump_window'])
        self._detection_args = None  # the detection's objects changed: _detection_arrays

    def _detection_arrays(self) -> tuple:
        """The detection's arguments of certified_observer.observe_sample (inert ones
        without jump detection), built once per detection."""
        if self._detection_args is None:
            m = self.N.shape[1]
            inn, det = self.innovation, self.detector
            self._detection_args = (
                (False, np.zeros((m, 2)), 0.0, 1.0, np.zeros(INN_SIZE), 1.0, 1.0,
                 np.zeros((WINDOW_ROW + 1, m)), np.zeros(m), np.zeros(1 + m),
                 np.zeros(N_FLAGS, np.int64))
                if det is None else
                (True, inn._pinv, inn.input_step, inn.max_step, inn.S, det.kappa,
                 det.threshold, det.sums, det.prev, det.run, det.flags))
        return self._detection_args

    def _on_certified(self, t: float, x, u) -> str:
        """The certified observer's sample: certified_observer.observe_sample (the one
        composition, which the compiled reference loop runs too), then Detection."""
        from .certified_observer import JUMPED, RESTARTED, observe_jit
        obs = self.observer
        m = self.N.shape[1]
        f_bar, delta, f_seen = np.empty(m), np.empty(m), np.empty(m)
        status, saturated = observe_jit(
            obs._p, obs._L_bar, obs.N, obs.fmax, obs.max_substep, obs.input_step,
            obs.max_step, obs.S, obs._x_hat, obs._f_hat, obs._residual,
            *self._detection_arrays(), float(t), np.ascontiguousarray(x, dtype=float),
            np.ascontiguousarray(u, dtype=float), f_bar, delta, f_seen)
        if status != RESTARTED:
            obs.detection.update(t, f_seen, saturated)
        if status == JUMPED:
            obs.jumps += 1
            self.counters['jumps'] += 1
        self.counters['samples'] += 1
        return ''

    def _learn(self, t: float, x, u) -> None:
        """The identification's sample, then the observer on the learned arm (from this
        sample's interval on). A theta no arm has (manip_model.identification.arm_of) leaves
        the model as it was, counted. A step the identification took as the fault's and its
        test then found the arm's (a payload) moves the model instead, and the estimate goes
        back to the fault before it."""
        from manip_model.identification import arm_near
        ident = self.identifier
        try:
            jumps = ident.jumps
            theta, _ = ident.update(t, x[:2], x[2:], u)
            if self.detector is not None and not ident.settled:
                self.detector.hold()
            diagnosis = self._test_step(t, x, u, ident.jumps != jumps)
            if diagnosis is not None and diagnosis.kind == 'model':
                theta = ident.theta
            learned = arm_near(theta, self._model)
        except (ModelError, np.linalg.LinAlgError) as exc:
            self.counters['models_refused'] += 1
            self.counters['last_model_refused'] = str(exc)
            return
        self.theta, self.theta_std = theta, ident.theta_std
        set_arm(self.observer, learned)
        if self.innovation is not None:
            # (the certified observer's compiled step reads the observer's params for it)
            self.innovation.remodel(learned)
        if diagnosis is not None and diagnosis.kind == 'model':
            # what the estimate took of the step was the payload's: back to the fault the
            # identification holds (before the step, plus what the test fitted beside the
            # payload; the observer's own estimate then had the detector's alarm in it), and
            # the detector's window from here (the measurement's level moved with the model,
            # which is no jump). A jump of the estimate as any other (an observer's jumps
            # count it)
            self.observer.apply_jump(diagnosis.meta['f0'] - self.observer.f_hat)
            if self.detector is not None:
                self.detector.rearm()

    def _test_step(self, t: float, x, u, jumped: bool):
        """The step test's sample (fault_observer.model_change): a jump of the settled
        identification starts one; its end may move the model (a payload). Returns the
        StepDiagnosis it ended with at this sample, or None."""
        from manip_model.identification import N_THETA, arm_near, arm_of

        from .model_change import StepTest
        ident, test = self.identifier, self._step_test
        if test is not None and jumped:
            # the gate fires sample after sample while a step's torque is unexplained: one
            # step per window (a second one within it is taken as the same)
            self.counters['gates_in_test'] += 1
        if test is None:
            if jumped and ident.settled and ident.before_jump is not None:
                _, before, _ = ident.before_jump
                try:
                    arm = arm_of(before[:N_THETA], self._model.g)
                except ModelError:
                    arm = self.observer.arm
                self._step_base = ident.before_jump  # (the gate may fire again meanwhile)
                self._step_test = StepTest(
                    t, x[:2], x[2:], u, before[:N_THETA], before[N_THETA:], self.N,
                    (arm.l1, arm.l2), self._model.g, self._model.coulomb_velocity,
                    self.params['input_step'], self._step_settings)
            return None
        diagnosis = test.update(t, x[:2], x[2:], u)
        if not test.done:
            return None
        self._step_test = None
        if diagnosis is None:
            self.counters['steps_undecided'] += 1
            self.counters['last_undecided'] = test.undecided
            return None
        diagnosis.meta['f0'] = test.f0 + diagnosis.meta['fault_step']
        if diagnosis.kind == 'model':
            dtheta = test.d * float(diagnosis.size[0])
            try:  # the loaded arm must be one the loop may take, or nothing changes
                arm_near(test.theta0 + dtheta, self._model)
            except ModelError as exc:
                self.counters['steps_undecided'] += 1
                self.counters['last_undecided'] = f'the model change is refused: {exc}'
                return None
            ident.take_step_as_model(
                t, self._step_base, dtheta, diagnosis.meta['fault_step'],
                float(np.linalg.norm(test.d)) * diagnosis.meta['size_std'])
            self.counters['model_changes'] += 1
        else:
            self.counters['faults_diagnosed'] += 1
        if len(self.diagnoses) < MAX_DIAGNOSES:
            self.diagnoses.append(diagnosis)
        return diagnosis

    def all_dropped(self) -> str | None:
        """When every sample so far (ALL_DROPPED_AFTER at least) was dropped: why, with the fix
        when it is the stamp bound (a replayed bag's stamps are as old as the recording)."""
        c = self.counters
        if c['samples'] or c['dropped'] < ALL_DROPPED_AFTER:
            return None
        reason = c['last_drop_reason']
        fix = (' Replaying a recorded run? Its stamps are as old as the recording: use '
               '`ftc-replay BAG --diagnose`, or set max_stamp_offset and max_future_stamp to 0 '
               '(off), or replay with --clock into use_sim_time.'
               if reason.startswith('stamp') else '')
        return f"every sample so far ({c['dropped']}) was dropped: {reason}.{fix}"

    def drop(self, reason: str) -> str:
        self.counters['dropped'] += 1
        self.counters['last_drop_reason'] = reason
        return reason

    def on_sample(self, t: float, x: np.ndarray, u: np.ndarray, now: float | None = None) -> str:
        """Integrate up to the sample at t [s]; returns '' or the reason it was dropped.
        `now` [s]: the clock, against which a stamp may be at most max_stamp_offset off."""
        bound, future = self.params['max_stamp_offset'], self.params['max_future_stamp']
        if now is not None and ((bound > 0.0 and not abs(now - t) <= bound)
                                or (future > 0.0 and not t - now <= future)):
            return self.drop(f'stamp {t:.3f} s is {t - now:+.3f} s from the clock')
        if t <= self._last_stamp:
            return self.drop('stamp not after the previous one')
        self._last_stamp = t
        if self.identifier is not None and np.shape(x) == (4,) and np.shape(u) == (2,) \
                and np.all(np.isfinite(x)) and np.all(np.isfinite(u)):
            self._learn(t, x, u)
        obs = self.observer
        if self.certified and np.shape(x) == (4,) and np.shape(u) == (2,):
            return self._on_certified(t, x, u)
        try:
            if self._with_velocity:
                obs.update(t, x[:2], u, x[2:])
            else:
                obs.update(t, x[:2], u)
            f_bar = (self.innovation.update(t, x[:2], x[2:], u)
                     if self.detector is not None else None)
        except PluginError as exc:
            # a design of another package failed on this sample: the estimate holds its last
            # value and the sample is answered as any other (lockstep waits for its answer)
            self.counters['plugin_errors'] += 1
            self.counters['last_plugin_error'] = str(exc)
            self.counters['samples'] += 1
            return ''
        except ModelError:
            # the integration went non-finite inside the model (e.g. the plant restarted and
            # its state jumped): start over from this sample, counted, as for a non-finite
            # state
            obs.resets += 1
            obs.reset(x[:2])
            if self.detector is not None:
                self.__init_detection()
            self.counters['samples'] += 1
            return ''
        if self.detector is not None:
            event = self.detector.update(t, f_bar) if f_bar is not None else None
            if event is not None:
                # a step is not a ramp: move the estimate to the new level now
                if self.certified:
                    obs.apply_jump(event.level - obs.f_hat)
                else:
                    obs.apply_jump(event.level - obs.f_hat, dq=x[2:])
                self.counters['jumps'] += 1
        self.counters['samples'] += 1
        return ''

    def health(self) -> tuple[int, str, dict]:
        o, det = self.observer, self.observer.detection
        level = 1 if det.status in (FAULT_DETECTED, SATURATED) or self.counters['dropped'] \
            or self.counters['plugin_errors'] else 0
        nothing = self.all_dropped()
        return (2 if nothing else level), nothing or det.status, {
            **self.counters, 'status': det.status,
            'fault_onset': '' if det.onset is None else f'{det.onset:.6f}',
            'f_hat': ' '.join(f'{v:.4f}' for v in o.f_hat),
            'residual': ' '.join(f'{v:.3e}' for v in o.residual),
            'resets': o.resets, 'gaps': o.gaps, 'gains_source': self.params['gains_source'],
            **({} if self.identifier is None else {
                'theta': ' '.join(f'{v:.5g}' for v in self.theta),
                'identification_excited': self.identifier.excited,
                'identification_settled': self.identifier.settled,
                'identification_jumps': self.identifier.jumps,
                'last_diagnosis': self.diagnoses[-1].describe() if self.diagnoses else ''})}
