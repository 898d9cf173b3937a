"""The reference loop compiled: ftc_analysis.sim.simulate's composition of the plant, the
delay line, the observer and the controller on one time grid, as one numba kernel over the
same shared functions the runtimes and nodes run (no equation here):

- the plant's RK4 step and fault profile (manip_plant.plant.physics_step,
  manip_plant.faults.profile_value) and its timeout policy (manip_plant.plant.timeout_torque);
- the delay line's draws (netdelay_relay.delay_line.DelayLine.draw_releases, made ahead: the
  arrival times on the grid are known);
- the certified observer's sample with the momentum innovation, the CUSUM and a detected
  jump applied (fault_observer.certified_observer.observe_sample, which ObserverRuntime runs);
- the laws (ftc_controller.laws.law_torque), the trajectory (manip_model.trajectory), the
  estimate's slope (ftc_controller.fault_rate.rate_update), both predictors
  (ftc_controller.predictor.exact_predict, incremental_predict, history_record) and the command
  instant (ftc_common.command_grid.act_instant).

What is written here is the loop's order of events (sim.simulate's) and the controller's tick
decisions (ControllerRuntime.tick's) for the configurations `FastLoop._unsupported` accepts,
where the runtimes' input checks cannot fire on one grid (stamps in order and within their
bounds).
tests/test_fast_loop.py holds it to simulate() to 1e-9 rad on the configurations it runs;
simulate() takes this path by itself when it can (`fast`).

The kernel runs a range of physics steps on the state arrays (built by `_Loop` from the same
runtimes simulate builds, so every parameter and default is theirs), so a run can be cut into
pieces for progress reports. Units: s, rad, rad/s, N m; stamps int64 ns.
"""
from __future__ import annotations

import math
import sys
import time

import numpy as np
from numba import njit
from numba.extending import register_jitable

from fault_observer import certified_observer, certified_step, jump_detector
from fault_observer.certified_observer import (JUMPED, RESTARTED, CertifiedFaultObserver,
                                               observe_sample)
from fault_observer.jump_detector import INN_SIZE, N_FLAGS, WINDOW_ROW
from fault_observer.observer import Detection
from fault_observer.runtime import ObserverRuntime
from ftc_common import command_grid
from ftc_common.command_grid import act_instant
from ftc_controller import fault_rate, laws, predictor
from ftc_controller.fault_rate import rate_update
from ftc_controller.laws import law_torque
from ftc_controller.predictor import (NON_FINITE, PREDICTED, REANCHORS, ExactPredictor,
                                      IncrementalPredictor, exact_predict, history_record,
                                      incremental_predict)
from ftc_controller import runtime as controller_runtime
from ftc_controller.runtime import ControllerRuntime, fault_from_torque
from manip_model import PLAUSIBLE, trajectory
from manip_model.kernels import callee_key, rebound, rebuilt, registered, source_key
from manip_model.trajectory import SinusoidalTrajectory, sinusoid_sample
from manip_plant import faults, plant, sensors as plant_sensors
from manip_plant.faults import profile_value
from manip_plant.sensors import measure
from manip_plant.plant import TIMEOUT_POLICIES, physics_step, timeout_torque
from manip_plant.runtime import PlantRuntime
from netdelay_relay import delay_line
from netdelay_relay.delay_line import TIME_EPS
from netdelay_relay.runtime import RelayRuntime

from .result import SimResult
from .scenario import Scenario

register_jitable(act_instant)

#: fault estimate sources the kernel runs
SOURCES = {'zero': 0, 'oracle': 1, 'observer': 2}
ZERO_SOURCE, ORACLE, OBSERVER = 0, 1, 2

# -- the configuration, as two arrays (indices) ---------------------------------------------
(H, DURATION, VELOCITY_LIMIT, PLANT_EFFORT_LIMIT, COMMAND_LIMIT, COMMAND_TIMEOUT,
 TIMEOUT_DAMPING, TIMEOUT_STIFFNESS, LATENCY, LOOP_PERIOD, TRANSIT, MAX_HORIZON, PRED_H,
 REFRESH, DIV_THRESHOLD, DIV_GRACE, ESTIMATE_TIMEOUT, CTL_EFFORT_LIMIT, RATE_WINDOW,
 RATE_MAX, RATE_JUMP, FMAX, MAX_SUBSTEP, OBS_INPUT_STEP, OBS_MAX_STEP, INN_INPUT_STEP,
 INN_MAX_STEP, KAPPA, JUMP_THRESHOLD, SIM_DIV_THRESHOLD, PLAUSIBLE_LIMIT, PAYLOAD_MASS,
 RESOLUTION, SIGMA, TICK_PERIOD, N_CF) = range(36)
(STEPS, DECIMATION, TRUTH_DECIMATION, CTL_EVERY, POLICY, SOURCE, USE_PREDICTOR,
 INCREMENTAL, CHUNK, LATEST, LAW_KIND, CORRECTED, COMPENSATE, HAS_RATE, STALE_ZERO,
 DETECTION, FAULT_KIND, RECORD_PREDICTIONS, DELAYED_FRAME, PAYLOAD_STEP, N_CI) = range(21)

# -- the loop's own state (indices into `LS`, float64) ---------------------------------------
# plant: has a command, its time, in timeout, the command, q_hold, run state (0 running,
# 1 safety stop, 2 completed); controller: has a sample, commanding since (NaN: not),
# diverged at (NaN), the sample's (t, x, u); the loop's diverged_at (NaN); observer: last stamp
(HAS_CMD, CMD_TIME, IN_TIMEOUT, CMD, Q_HOLD, RUN_STATE, HAS_LATEST, COMMANDING_SINCE,
 CTL_DIVERGED_AT, LATEST_T, LATEST_X, LATEST_U, SIM_DIVERGED_AT, OBS_LAST_STAMP, LAST_U,
 LAST_NF, HAS_LAST_U, N_LS) = (0, 1, 2, 3, 5, 7, 8, 9, 10, 11, 12, 16, 18, 19, 20, 22, 24, 25)
# (the predictor's last recorded command u and fault torque N f, for ExactPredictor.fault_from)
# int64 state `LI`: steps taken, samples out (j), next release to scan, estimates, commands,
# last sample stamp, estimate stamp, counters
(K, J, RELEASE_NEXT, N_EST, N_COMMANDS, LAST_STAMP_NS, F_STAMP_NS, TICKS, HORIZON_REJECTED,
 MODEL_ERRORS, STALE_ESTIMATE_TICKS, ESTIMATES_DROPPED, COMMANDS_REJECTED, OBS_JUMPS,
 OBS_RESETS, OBS_DROPPED, TORQUE_ERRORS, N_LI) = range(18)


@register_jitable
def _nf(N, f, out):
    """out = N f (2,)."""
    for i in range(2):
        v = 0.0
        for j in range(N.shape[1]):
            v += N[i, j] * f[j]
        out[i] = v


@register_jitable
def _set_estimate(CF, CI, LI, stamp_ns, f, f_hat, RT, RF, RI, Rline, rate):
    """ControllerRuntime._set_estimate."""
    f_hat[:] = f
    LI[F_STAMP_NS] = stamp_ns
    if CI[HAS_RATE]:
        rate_update(CF[RATE_WINDOW], CF[RATE_MAX], CF[RATE_JUMP], RT, RF, RI, Rline, rate,
                    stamp_ns * 1e-9, f)


@register_jitable
def _on_fault_torque(CF, CI, LI, N_pinv, stamp_ns, effort, f_hat, RT, RF, RI, Rline, rate):
    """ControllerRuntime.on_fault_torque (on the grid: stamps in order, no clock bound)."""
    for i in range(2):
        if not (math.isfinite(effort[i]) and abs(effort[i]) <= CF[PLAUSIBLE_LIMIT]):
            LI[ESTIMATES_DROPPED] += 1
            return False
    if stamp_ns < LI[F_STAMP_NS]:
        LI[ESTIMATES_DROPPED] += 1
        return False
    f = fault_from_torque(N_pinv, effort, np.empty(N_pinv.shape[0]))
    _set_estimate(CF, CI, LI, stamp_ns, f, f_hat, RT, RF, RI, Rline, rate)
    return True


@register_jitable
def _fault_from(CF, LS, N, HT, HU, HI, t, f):
    """ExactPredictor.fault_from on the history arrays ('recorded': the oracle's)."""
    n = HI[1]
    if LS[HAS_LAST_U] == 0.0 or n == 0 or not t > HT[HI[0] + n - 1]:
        return True
    nf = np.empty(2)
    _nf(N, f, nf)
    if nf[0] == LS[LAST_NF] and nf[1] == LS[LAST_NF + 1]:
        return True
    tau = np.empty(2)
    tau[0], tau[1] = LS[LAST_U] + nf[0], LS[LAST_U + 1] + nf[1]
    LS[LAST_NF], LS[LAST_NF + 1] = nf[0], nf[1]
    return history_record(HT, HU, HI, CF[MAX_HORIZON], t, tau)


@register_jitable
def _is_stale(CF, LS, step):
    """PlantSimulator._is_stale at physics step `step`."""
    return LS[HAS_CMD] == 0.0 or step * CF[H] - LS[CMD_TIME] > CF[COMMAND_TIMEOUT] + 1e-12


@register_jitable
def _held_torque(CF, CI, LS, P, x, step):
    """PlantSimulator.held_torque at physics step `step`: (tau1, tau2, stale)."""
    stale = _is_stale(CF, LS, step)
    if stale:
        u0, u1 = timeout_torque(P, CI[POLICY], x, LS[Q_HOLD:Q_HOLD + 2], CF[TIMEOUT_DAMPING],
                                CF[TIMEOUT_STIFFNESS])
    else:
        u0, u1 = LS[CMD], LS[CMD + 1]
    lim = CF[PLANT_EFFORT_LIMIT]
    return min(max(u0, -lim), lim), min(max(u1, -lim), lim), stale


#: what _tick returns
NO_COMMAND, COMMAND, NO_ROOM_TICK = 0, 1, -1


@register_jitable
def _tick(CF, CI, LS, LI, P, N, G, D_dbar, traj, now, f_hat, rate, HT, HU, HI, MT, MX, ST, SX,
          PI, offset, before0, f_last, desired, f_use, f_rate, x_law, before, f0, slope, nf,
          u):
    """ControllerRuntime.tick at `now` (a tick on the grid, time origin 0, the sample's
    arrival its clock) with DelayCompensatedLaw.command and the predictor's record: the
    command into u, or why none."""
    LI[TICKS] += 1
    if not math.isnan(LS[CTL_DIVERGED_AT]):
        return NO_COMMAND
    if LS[HAS_LATEST] == 0.0:
        LS[COMMANDING_SINCE] = np.nan
        return NO_COMMAND
    t = now - 0.0
    t_s = LS[LATEST_T] - 0.0
    x_s = LS[LATEST_X:LATEST_X + 4]
    u_s = LS[LATEST_U:LATEST_U + 2]
    if math.isnan(LS[COMMANDING_SINCE]):
        LS[COMMANDING_SINCE] = now
    if CF[DIV_THRESHOLD] > 0.0 and now - LS[COMMANDING_SINCE] >= CF[DIV_GRACE]:
        sinusoid_sample(traj, t_s, desired)
        error = max(abs(desired[0, 0] - x_s[0]), abs(desired[0, 1] - x_s[1]))
        if not error <= CF[DIV_THRESHOLD]:
            LS[CTL_DIVERGED_AT] = t_s
            return NO_COMMAND
    m = f_hat.shape[0]
    f_use[:] = f_hat
    f_record = np.empty(m)  # the fault at the middle of this command's piece (the oracle's)
    has_rate = CI[HAS_RATE] != 0
    if has_rate:
        f_rate[:] = rate
    if CI[SOURCE] != ZERO_SOURCE and LI[LAST_STAMP_NS] >= 0 and \
            (LI[LAST_STAMP_NS] - LI[F_STAMP_NS]) * 1e-9 > CF[ESTIMATE_TIMEOUT]:
        LI[STALE_ESTIMATE_TICKS] += 1  # the stale estimate policy: no slope, held or zero
        has_rate = False
        if CI[STALE_ZERO]:
            f_use[:] = 0.0
    has_f_time = CI[DELAYED_FRAME] == 0 and has_rate
    f_time = LI[F_STAMP_NS] * 1e-9 - 0.0 if has_f_time else 0.0
    t_act = act_instant(t, CF[LOOP_PERIOD], CF[LATENCY], CF[TRANSIT])
    latest = CI[LATEST] != 0
    if CI[USE_PREDICTOR]:
        horizon = t_act - t_s
        if not 0.0 <= horizon <= CF[MAX_HORIZON]:
            LI[HORIZON_REJECTED] += 1
            return NO_COMMAND
        # ExactPredictor._ext and _before
        if latest:
            _nf(N, f_use, f0)
            if has_rate:
                _nf(N, f_rate, slope)
            else:
                slope[:] = 0.0
            before[:] = u_s
        else:
            f0[:] = 0.0
            slope[:] = 0.0
            _nf(N, f_use, nf)
            before[0], before[1] = u_s[0] + nf[0], u_s[1] + nf[1]
        if not latest:
            # ExactPredictor.fault_from (DelayCompensatedLaw.command): the fault from the tick
            f_now = np.empty(m)
            for i in range(m):
                f_now[i] = f_use[i] + f_rate[i] * (0.5 * (t + t_act) - f_time) \
                    if has_f_time else f_use[i]
            if not _fault_from(CF, LS, N, HT, HU, HI, t, f_now):
                return NO_ROOM_TICK
        hist_t, hist_u = HT[HI[0]:HI[0] + HI[1]], HU[HI[0]:HI[0] + HI[1]]
        if CI[INCREMENTAL]:
            status = incremental_predict(P, hist_t, hist_u, CF[PRED_H], CI[CHUNK], CF[REFRESH],
                                         t_s, x_s, before, f0, slope, f_use, t_act,
                                         MT, MX, ST, SX, PI, offset, before0, f_last, x_law)
            if status == NON_FINITE:
                LI[MODEL_ERRORS] += 1
                return NO_COMMAND
            if status != PREDICTED:
                return NO_ROOM_TICK
        elif not exact_predict(P, hist_t, hist_u, t_s, x_s, before, f0, slope, t_act,
                               CF[PRED_H], x_law):
            LI[MODEL_ERRORS] += 1
            return NO_COMMAND
        sinusoid_sample(traj, t_act, desired)
        if has_f_time:  # DelayCompensatedLaw.command: the command's piece, at its middle
            end = t + CF[TICK_PERIOD]
            end = end if end > t_act else t_act + CF[TICK_PERIOD]
            for i in range(m):
                f_record[i] = f_use[i] + f_rate[i] * (0.5 * (t_act + end) - f_time)
        if has_rate:
            dt = t_act - f_time if has_f_time else horizon
            for i in range(m):
                f_use[i] = f_use[i] + f_rate[i] * dt
    else:
        x_law[:] = x_s
        sinusoid_sample(traj, t, desired)
        if has_rate and has_f_time and t > f_time:
            for i in range(m):
                f_use[i] = f_use[i] + f_rate[i] * (t - f_time)
    if CI[COMPENSATE]:
        _nf(N, f_use, nf)
    else:
        nf[:] = 0.0
    u0, u1 = law_torque(CI[LAW_KIND], P, G, CI[CORRECTED] != 0, D_dbar, x_law[:2],
                        x_law[2:], desired[0], desired[1], desired[2], nf)
    lim = CF[CTL_EFFORT_LIMIT]
    finite = math.isfinite(u0) and math.isfinite(u1)
    if finite and not (abs(u0) <= lim and abs(u1) <= lim):
        u0, u1 = min(max(u0, -lim), lim), min(max(u1, -lim), lim)
    u[0], u[1] = u0, u1
    # the predictor's record: the model torque of the command's piece
    if latest:
        tau0, tau1 = u0, u1
    else:
        # the piece's middle where DelayCompensatedLaw.command takes it, else the law's
        _nf(N, f_record if CI[USE_PREDICTOR] and has_f_time else f_use, nf)
        tau0, tau1 = u0 + nf[0], u1 + nf[1]
        LS[LAST_U], LS[LAST_U + 1], LS[LAST_NF], LS[LAST_NF + 1] = u0, u1, nf[0], nf[1]
        LS[HAS_LAST_U] = 1.0
    tau = np.empty(2)
    tau[0], tau[1] = tau0, tau1
    if not history_record(HT, HU, HI, CF[MAX_HORIZON], t_act, tau):
        return NO_ROOM_TICK
    if not finite:
        LI[MODEL_ERRORS] += 1  # never publish what the plant would have to reject
        LI[TORQUE_ERRORS] += 1  # the law's own (a plugin's: PluginTorqueError)
        return NO_COMMAND
    return COMMAND


def _build(key: int):
    """The cached kernel; `key` only enters numba's cache key (a closure constant)."""

    @njit(cache=True, fastmath=False, error_model='numpy')
    def run_steps(k_end, CF, CI, P, P_plant, N, N_pinv, fault_c, traj, G, D_dbar, stamps,
                  releases, Z, out_mx,
                  LS, LI, x, out_t, out_q, out_dq, out_qdes, out_u, out_f, out_fhat,
                  est_t, est_f, det_f, commands, predictions, f_hat, RT, RF, RI, Rline, rate,
                  HT, HU, HI, MT, MX, ST, SX, PI, offset, before0, f_last,
                  OS, x_hat, obs_f, residual, N_obs, L_bar, inn_pinv, inn_S, sums, prev, run,
                  flags):
        """The loop of sim.simulate from step LI[K] to k_end (or the plant's stop); returns
        1 when the run is over, 0 when k_end is reached before, -1 if a buffer had no room
        (a sizing bug: the caller says so). P is the arm model the controller and the observer
        hold, P_plant the true arm's (its m2 grows at the payload step)."""
        key  # noqa: B018  (keys the cache on every module whose functions it compiles)
        h = CF[H]
        m = N.shape[1]
        desired = np.empty((3, 2))
        eff = np.empty(2)
        nf = np.empty(2)
        f_use = np.empty(m)
        f_rate = np.empty(m)
        x_law = np.empty(4)
        xs = np.empty(4)
        us = np.empty(2)
        before = np.empty(2)
        f0 = np.zeros(2)
        slope = np.zeros(2)
        f_bar = np.empty(m)
        delta = np.empty(m)
        f_seen = np.empty(m)
        u = np.empty(2)
        applied = np.empty(2)
        no_extra = np.zeros((3, 2))
        while LI[K] < k_end:
            k = LI[K]
            t = k * h
            # -- what the plant emits before the step ------------------------------------
            sample_due = k % CI[DECIMATION] == 0
            truth_due = k % CI[TRUTH_DECIMATION] == 0
            if sample_due or truth_due:
                stamp_ns = stamps[k]
                fv = profile_value(CI[FAULT_KIND], fault_c, t)
                for i in range(2):
                    v = 0.0
                    for jj in range(m):
                        v += N[i, jj] * fv
                    eff[i] = v
                if sample_due:
                    j = LI[J]
                    u0, u1, _ = _held_torque(CF, CI, LS, P_plant, x, k)
                    sinusoid_sample(traj, t, desired)
                    out_t[j] = t
                    out_q[j, 0], out_q[j, 1] = x[0], x[1]
                    out_dq[j, 0], out_dq[j, 1] = x[2], x[3]
                    out_qdes[j, 0], out_qdes[j, 1] = desired[0, 0], desired[0, 1]
                    out_u[j, 0], out_u[j, 1] = u0, u1
                    out_f[j, 0], out_f[j, 1] = eff[0], eff[1]
                    out_fhat[j] = f_hat
                    measure(x, CF[RESOLUTION], CF[SIGMA], Z[j], out_mx[j])  # what is sent
                    LI[J] = j + 1
                    err = max(abs(desired[0, 0] - x[0]), abs(desired[0, 1] - x[1]))
                    if math.isnan(LS[SIM_DIVERGED_AT]) and not err <= CF[SIM_DIV_THRESHOLD]:
                        LS[SIM_DIVERGED_AT] = t
                if truth_due and CI[SOURCE] == ORACLE:
                    _on_fault_torque(CF, CI, LI, N_pinv, stamp_ns, eff, f_hat, RT, RF, RI,
                                     Rline, rate)
            # -- the delay line releases what is due by the step's time --------------------
            tick_ns = stamps[k]
            now = tick_ns * 1e-9
            while LI[RELEASE_NEXT] < LI[J]:
                r = LI[RELEASE_NEXT]
                if math.isnan(releases[r]):
                    LI[RELEASE_NEXT] = r + 1
                    continue
                if not releases[r] <= now + TIME_EPS:
                    break
                LI[RELEASE_NEXT] = r + 1
                s_ns = stamps[r * CI[DECIMATION]]
                xs[0], xs[1], xs[2], xs[3] = out_mx[r, 0], out_mx[r, 1], out_mx[r, 2], \
                    out_mx[r, 3]
                us[0], us[1] = out_u[r, 0], out_u[r, 1]
                # ControllerRuntime.on_sample (stamps in order and within bounds on the grid)
                LS[HAS_LATEST] = 1.0
                LS[LATEST_T] = s_ns * 1e-9
                LS[LATEST_X:LATEST_X + 4] = xs
                LS[LATEST_U:LATEST_U + 2] = us
                LI[LAST_STAMP_NS] = s_ns
                if CI[SOURCE] == OBSERVER:
                    ts = s_ns * 1e-9
                    # ObserverRuntime.on_sample with the certified observer
                    if not ts <= LS[OBS_LAST_STAMP]:
                        LS[OBS_LAST_STAMP] = ts
                        status, _ = observe_sample(
                            P, L_bar, N_obs, CF[FMAX], CF[MAX_SUBSTEP], CF[OBS_INPUT_STEP],
                            CF[OBS_MAX_STEP], OS, x_hat, obs_f, residual, CI[DETECTION] != 0,
                            inn_pinv, CF[INN_INPUT_STEP], CF[INN_MAX_STEP], inn_S, CF[KAPPA],
                            CF[JUMP_THRESHOLD], sums, prev, run, flags, ts, xs, us, f_bar,
                            delta, f_seen)
                        if status == RESTARTED:
                            det_f[LI[N_EST]] = np.nan
                        else:
                            det_f[LI[N_EST]] = f_seen  # what Detection saw (before a jump)
                        if status == JUMPED:
                            LI[OBS_JUMPS] += 1
                    else:
                        LI[OBS_DROPPED] += 1
                        det_f[LI[N_EST]] = np.nan
                    est_t[LI[N_EST]] = ts
                    est_f[LI[N_EST]] = obs_f
                    LI[N_EST] += 1
                    _nf(N_obs, obs_f, nf)
                    _on_fault_torque(CF, CI, LI, N_pinv, s_ns, nf, f_hat, RT, RF, RI, Rline,
                                     rate)
            # -- the control tick ----------------------------------------------------------
            has_command = False
            if k % CI[CTL_EVERY] == 0:
                outcome = _tick(CF, CI, LS, LI, P, N, G, D_dbar, traj, now, f_hat, rate, HT,
                                HU, HI, MT, MX, ST, SX, PI, offset, before0, f_last, desired,
                                f_use, f_rate, x_law, before, f0, slope, nf, u)
                if outcome == NO_ROOM_TICK:
                    return -1
                has_command = outcome == COMMAND
                if has_command:
                    c = LI[N_COMMANDS]
                    commands[c, 0], commands[c, 1], commands[c, 2] = now, u[0], u[1]
                    if CI[RECORD_PREDICTIONS]:
                        predictions[c, 0] = act_instant(now, CF[LOOP_PERIOD], CF[LATENCY],
                                                        CF[TRANSIT])
                        predictions[c, 1:] = x_law
                    LI[N_COMMANDS] = c + 1
            # -- the physics step (PlantSimulator.step, PlantRuntime.step) -----------------
            stale = _is_stale(CF, LS, k)
            if stale and LS[IN_TIMEOUT] == 0.0:
                LS[Q_HOLD], LS[Q_HOLD + 1] = x[0], x[1]  # where the timeout found the arm
            LS[IN_TIMEOUT] = 1.0 if stale else 0.0
            applied[0], applied[1], _ = _held_torque(CF, CI, LS, P_plant, x, k)
            if k == CI[PAYLOAD_STEP]:
                P_plant[3] = P_plant[3] + CF[PAYLOAD_MASS]
            x[0], x[1], x[2], x[3] = physics_step(P_plant, x, applied, N, CI[FAULT_KIND],
                                                  fault_c, no_extra, t, h)
            LI[K] = k + 1
            if has_command:
                # PlantSimulator.set_command, taken at once (on a command step: unsupported)
                if (math.isfinite(u[0]) and math.isfinite(u[1])
                        and abs(u[0]) <= CF[COMMAND_LIMIT] and abs(u[1]) <= CF[COMMAND_LIMIT]):
                    LS[CMD], LS[CMD + 1] = u[0], u[1]
                    LS[CMD_TIME] = (k + 1) * h
                    LS[HAS_CMD] = 1.0
                else:
                    LI[COMMANDS_REJECTED] += 1
            if CF[VELOCITY_LIMIT] > 0.0 and not (abs(x[2]) <= CF[VELOCITY_LIMIT]
                                                 and abs(x[3]) <= CF[VELOCITY_LIMIT]):
                LS[RUN_STATE] = 1.0
                return 1
            if CF[DURATION] > 0.0 and (k + 1) * h >= CF[DURATION] - 0.5 * h:
                LS[RUN_STATE] = 2.0
                return 1
        return 1 if LI[K] >= CI[STEPS] else 0

    return run_steps

#: the modules whose registered functions the kernel compiles: its cache key
_MODULES = (sys.modules[__name__], plant, faults, plant_sensors, delay_line, certified_step,
            jump_detector, certified_observer, laws, fault_rate, predictor, trajectory,
            command_grid, controller_runtime)
run_steps = _build(source_key(*_MODULES))
_PLUGIN_KERNELS: dict = {}


def kernel_for(law):
    """run_steps, or for a plugin law with a compiled torque (laws.PluginLaw) the same
    kernel over that torque in place of law_torque, built once per process and cached on
    disk, keyed on the plugin's package too (manip_model.kernels.callee_key)."""
    law_fn = getattr(type(law), 'compiled_torque', None)
    if law_fn is None:
        return run_steps
    kernel = _PLUGIN_KERNELS.get(law_fn)
    if kernel is None:
        tick = register_jitable(rebound(_tick, law_torque=registered(law_fn)))
        key = source_key(*_MODULES) ^ callee_key(law_fn)
        kernel = _PLUGIN_KERNELS[law_fn] = rebuilt(run_steps, key, _tick=tick)
    return kernel


class PluginTorqueError(ValueError):
    """A plugin law's compiled torque failed in the compiled loop: sim.simulate then runs the
    scenario again in the interpreted loop, which contains the failure as the nodes do."""


class FastLoop:
    """One scenario's runtimes (built as sim.simulate builds them) and the kernel's state
    arrays. `reason` is why the kernel cannot run it (None: it can)."""

    def __init__(self, scn: Scenario, params: dict, plant: PlantRuntime, relay: RelayRuntime,
                 observer: ObserverRuntime | None, ctl: ControllerRuntime,
                 record_predictions: bool = False) -> None:
        """The runtimes and parameters sim.simulate built for `scn` (fresh: the run
        changes their state)."""
        self.scn, self.params = scn, params
        self.plant, self.relay, self.observer, self.ctl = plant, relay, observer, ctl
        self.source = scn['fault_estimate']
        self.record_predictions = record_predictions
        self.reason = self._unsupported()

    def _unsupported(self) -> str | None:
        sim, ctl, line, p = self.plant.sim, self.ctl, self.relay.line, self.params
        cp = p['ftc_controller']
        ctl_every = int(round(self.scn['rates']['physics'] / self.scn['rates']['control']))
        checks = (
            (self.source in SOURCES, f'fault estimate {self.source!r}'),
            (self.observer is None or (
                isinstance(self.observer.observer, CertifiedFaultObserver)),
             f"the observer design {p['fault_observer']['design']!r}: only the certified one "
             'is compiled (the interpreted loop runs the others)'),
            (sim._fault_data is not None, 'a fault profile other than section 5.1\'s'),
            (not sim._has_disturbance, 'a disturbance'),
            (sim.command_period in (0, 1, ctl_every), 'a command rate off the control grid'),
            (not self.plant.timed_commands, 'timed commands'),
            (line.preserve_order, 'reordering jitter (preserve_order false)'),
            (line.max_queue > math.ceil((line.delay + line.jitter)
                                        * p['relay']['expected_rate']) + 2,
             'a delay-line bound that drops messages'),
            (cp['rejoin_time'] <= 0.0, 'rejoin_time'),
            (cp['time_origin'] == 0.0, 'a time origin other than 0'),
            (cp['max_stamp_offset'] > line.delay + line.jitter + 1e-3,
             'a stamp bound within the delay'),
            (isinstance(ctl.predictor, (ExactPredictor, IncrementalPredictor)), 'predictor'),
            (type(ctl.base_trajectory) is SinusoidalTrajectory, 'trajectory'),
            (ctl.N.shape[1] == 1 or self.observer is None, 'a multi-column N'),
            (self.observer is None or self.observer.observer.arm == ctl.arm,
             'an observer holding another arm model than the controller'),
            (not p['fault_observer']['learn_model'] and not ctl.learned,
             'a learned model (model.learn): the identification is not compiled (the '
             'interpreted loop runs it)'),
            (getattr(ctl.law, 'kind', None) is not None,
             f"the law {cp['controller']!r}: it has no compiled torque (a law of another "
             'package without compiled_torque; the interpreted loop runs it)'),
        )
        for ok, what in checks:
            if not ok:
                return f'the compiled loop does not run {what}'
        return None

    def run(self, progress=None):
        """Run the scenario; returns the sim.SimResult simulate() would."""
        if self.reason is not None:
            raise ValueError(self.reason)
        scn, plant, sim, ctl, obs_rt = self.scn, self.plant, self.plant.sim, self.ctl, \
            self.observer
        wall0 = time.perf_counter()
        rates = scn['rates']
        h = sim.h
        steps = int(round(scn['duration'] * rates['physics']))
        ctl_every = int(round(rates['physics'] / rates['control']))
        dec = plant.decimation
        n_out = steps // dec + 1
        n_ticks = steps // ctl_every + 2
        stamps = np.rint(np.arange(steps + 1) * h * 1e9).astype(np.int64)
        s = stamps[::dec][:n_out]
        arrivals = (s // 1_000_000_000) + (s % 1_000_000_000) * 1e-9
        releases = self.relay.line.draw_releases(arrivals)
        law, pred, cp = ctl.law, ctl.predictor, ctl.params
        m = ctl.N.shape[1]
        CF = np.zeros(N_CF)
        CI = np.zeros(N_CI, np.int64)
        CF[H], CF[DURATION], CF[VELOCITY_LIMIT] = h, plant.duration, plant.velocity_limit
        CF[PLANT_EFFORT_LIMIT], CF[COMMAND_LIMIT] = sim.effort_limit, sim.command_limit
        CF[COMMAND_TIMEOUT], CF[TIMEOUT_DAMPING] = sim.command_timeout, sim.timeout_damping
        CF[TIMEOUT_STIFFNESS] = sim.timeout_stiffness
        loop = ctl.loop
        CF[LATENCY], CF[LOOP_PERIOD], CF[TRANSIT] = loop.latency, loop.period, loop.transit
        CF[TICK_PERIOD] = loop.tick_period
        CF[MAX_HORIZON], CF[PRED_H] = pred.history.horizon, pred.h
        CF[REFRESH] = getattr(pred, 'refresh', 0.0)
        CF[DIV_THRESHOLD], CF[DIV_GRACE] = ctl.divergence_threshold, cp['divergence_grace']
        CF[ESTIMATE_TIMEOUT], CF[CTL_EFFORT_LIMIT] = ctl.estimate_timeout, loop.effort_limit
        CF[SIM_DIV_THRESHOLD] = scn['divergence']['tracking_error']
        CF[PLAUSIBLE_LIMIT] = PLAUSIBLE
        rate_est = ctl.rate
        if rate_est is not None:
            CF[RATE_WINDOW], CF[RATE_MAX] = rate_est.window, rate_est.max_rate
            CF[RATE_JUMP] = rate_est.jump_threshold
        CI[STEPS], CI[DECIMATION], CI[TRUTH_DECIMATION] = steps, dec, plant.truth_decimation
        CI[CTL_EVERY], CI[POLICY] = ctl_every, TIMEOUT_POLICIES.index(sim.timeout_policy)
        CI[SOURCE], CI[USE_PREDICTOR] = SOURCES[self.source], loop.use_predictor
        CI[INCREMENTAL] = isinstance(pred, IncrementalPredictor)
        CI[CHUNK] = getattr(pred, 'chunk', 2)
        CI[LATEST] = pred.fault_history == 'latest'
        CI[LAW_KIND], CI[CORRECTED] = law.kind, getattr(law, 'feedforward', '') == 'corrected'
        CI[COMPENSATE], CI[HAS_RATE] = law.compensate_fault, rate_est is not None
        CI[STALE_ZERO] = ctl.stale_estimate_policy == 'zero'
        CI[DETECTION] = obs_rt is not None and obs_rt.detector is not None
        CI[FAULT_KIND] = sim._fault_data[0]
        CI[RECORD_PREDICTIONS], CI[DELAYED_FRAME] = self.record_predictions, ctl.delayed_frame
        CI[PAYLOAD_STEP], CF[PAYLOAD_MASS] = sim._payload_step, sim.payload_mass
        sensors = plant.sensors
        CF[RESOLUTION], CF[SIGMA] = sensors.resolution, sensors.sigma
        out_mx = np.empty((n_out, 4))
        LS = np.zeros(N_LS)
        LS[IN_TIMEOUT] = 1.0
        LS[Q_HOLD:Q_HOLD + 2] = sim.q_hold
        LS[[COMMANDING_SINCE, CTL_DIVERGED_AT, SIM_DIVERGED_AT]] = np.nan
        LS[OBS_LAST_STAMP] = -np.inf
        LI = np.zeros(N_LI, np.int64)
        LI[LAST_STAMP_NS] = LI[F_STAMP_NS] = -1
        x = sim.x.copy()
        out = [np.empty((n_out, 2)) for _ in range(5)]
        out_t, out_fhat = np.empty(n_out), np.empty((n_out, m))
        est_t, est_f, det_f = np.empty(n_out), np.empty((n_out, m)), np.empty((n_out, m))
        commands, predictions = np.empty((n_ticks, 3)), np.empty((n_ticks, 5))
        f_hat = np.zeros(m)
        # the slope window, with room for every estimate in it
        cap = int(CF[RATE_WINDOW] * rates['publish']) + 16
        RT, RF = np.empty(2 * cap), np.empty((2 * cap, m))
        RI, Rline, rate = np.zeros(4, np.int64), np.zeros(1 + 2 * m), np.zeros(m)
        # the command history and the predictor's trajectories, likewise
        # (an oracle's fault adds an entry at each tick it changed by: fault_from)
        hist_cap = 4 * (int(CF[MAX_HORIZON] * rates['control']) + 200)
        HT, HU, HI = np.empty(hist_cap), np.empty((hist_cap, 2)), np.zeros(2, np.int64)
        traj_cap = 2 * hist_cap + 600
        MT, MX = np.empty(traj_cap), np.empty((traj_cap, 4))
        ST, SX = np.empty(traj_cap), np.empty((traj_cap, 4))
        PI = np.zeros(8, np.int64)
        offset, before0, f_last = np.zeros(4), np.zeros(2), np.zeros(m)
        if obs_rt is not None:
            o = obs_rt.observer
            OS, x_hat, obs_f, residual = o.S, o._x_hat, o._f_hat, o._residual
            N_obs, L_bar, fmax = o.N, o._L_bar, o.fmax
            CF[FMAX], CF[MAX_SUBSTEP], CF[OBS_INPUT_STEP] = fmax, o.max_substep, o.input_step
            CF[OBS_MAX_STEP] = o.max_step
            if obs_rt.detector is not None:
                inn, det = obs_rt.innovation, obs_rt.detector
                inn_pinv, inn_S = inn._pinv, inn.S
                CF[INN_INPUT_STEP], CF[INN_MAX_STEP] = inn.input_step, inn.max_step
                CF[KAPPA], CF[JUMP_THRESHOLD] = det.kappa, det.threshold
                sums, prev, run, flags = det.sums, det.prev, det.run, det.flags
            else:
                inn_pinv, inn_S = np.zeros((m, 2)), np.zeros(INN_SIZE)
                sums, prev = np.zeros((WINDOW_ROW + 1, m)), np.zeros(m)
                run, flags = np.zeros(1 + m), np.zeros(N_FLAGS, np.int64)
        else:
            OS, x_hat, obs_f, residual = np.zeros(12), np.zeros(4), np.zeros(m), np.zeros(4)
            N_obs, L_bar = np.ascontiguousarray(ctl.N), np.zeros((4 + m, 4))
            inn_pinv, inn_S = np.zeros((m, 2)), np.zeros(INN_SIZE)
            sums, prev = np.zeros((WINDOW_ROW + 1, m)), np.zeros(m)
            run, flags = np.zeros(1 + m), np.zeros(N_FLAGS, np.int64)
        traj = ctl.base_trajectory.rows
        args = (CF, CI, law._p, sim._params.copy(), sim.N, np.ascontiguousarray(ctl._N_pinv),
                sim._fault_data[1], traj, law.gain_stack, law.D_dbar, stamps, releases,
                sensors.draws(n_out), out_mx, LS, LI,
                x, out_t, *out, out_fhat, est_t, est_f, det_f, commands, predictions, f_hat,
                RT, RF, RI, Rline, rate, HT, HU, HI, MT, MX, ST, SX, PI, offset, before0,
                f_last, OS, x_hat, obs_f, residual, N_obs, L_bar, inn_pinv, inn_S, sums, prev,
                run, flags)
        kernel = kernel_for(law)
        plugin = kernel is not run_steps
        pieces = 20 if progress is not None else 1
        for i in range(1, pieces + 1):
            try:
                status = kernel(steps * i // pieces, *args)
            except Exception as exc:  # noqa: BLE001 - only a plugin's torque can raise here
                if not plugin or type(exc).__module__.startswith('numba'):
                    raise  # a compile error is a bug to see, not a tick's failure
                raise PluginTorqueError(
                    f"the law {cp['controller']!r}: its compiled torque raised "
                    f'{type(exc).__name__} in the compiled loop ({exc})') from exc
            if status < 0:
                raise RuntimeError('compiled loop: a buffer was too small (a sizing bug)')
            if status == 1:
                break
            if progress is not None:
                progress(LI[K] / steps)
        if plugin and LI[TORQUE_ERRORS]:
            # the nodes' torque (numba's Python error model) raises where this kernel's (NumPy's)
            # gives inf: only the interpreted loop fails a plugin's tick as the nodes do
            raise PluginTorqueError(
                f"the law {cp['controller']!r}: its compiled torque failed at "
                f'{int(LI[TORQUE_ERRORS])} ticks in the compiled loop')
        j, n_est, n_cmd = LI[J], LI[N_EST], LI[N_COMMANDS]
        diverged_at = None if math.isnan(LS[SIM_DIVERGED_AT]) else float(LS[SIM_DIVERGED_AT])
        t_end = LI[K] * h
        stopped = ''
        if LS[RUN_STATE] == 1.0:
            stopped = (f'safety stop: joint speed {np.round(x[2:], 1).tolist()} rad/s '
                       f'beyond {plant.velocity_limit:g} at t = {t_end:.3f} s')
            if diverged_at is None:
                diverged_at = t_end  # a safety stop counts as divergence, as in the report
        onset = None
        if obs_rt is not None:
            # the observer's Detection, replayed on what it saw (until its first onset)
            det = Detection(obs_rt.observer.detection.threshold,
                            obs_rt.observer.detection.hold_time)
            for t_e, f_e in zip(est_t[:n_est], det_f[:n_est]):
                if not np.isnan(f_e[0]):
                    det.update(float(t_e), f_e, False)
                    if det.first_onset is not None:
                        break
            onset = det.first_onset
        wall = time.perf_counter() - wall0
        sl = slice(0, j)
        q, dq, q_des, u, f = (a[sl] for a in out)
        return SimResult(scn, out_t[sl], q, dq, q_des, u, f, out_fhat[sl], diverged_at, wall,
                         extras={'reanchors': int(PI[REANCHORS]) if CI[INCREMENTAL] else 0,
                                 'estimate_t': est_t[:n_est].copy(),
                                 'estimate_f': est_f[:n_est].copy(),
                                 'fault_onset': onset,
                                 'jumps': int(LI[OBS_JUMPS]),
                                 'predictions': (predictions[:n_cmd].copy()
                                                 if self.record_predictions and
                                                 CI[USE_PREDICTOR] else np.empty((0, 5))),
                                 'commands': commands[:n_cmd].copy(),
                                 'stopped': stopped,
                                 **({} if sensors.exact else {'measured': out_mx[sl].copy()})})
