"""Metrics of a run from its sampled time series (arrays in, floats out; no ROS, no files).

Table 1 of the paper gives a "mean" and a "norm" of the tracking error without defining them
or the sample rate. Here, with e = q_des - q sampled at `sample_rate` over both joints:
mean = mean of |e| over all samples and joints [rad]; norm = 2-norm of the stacked samples
[rad], which grows with sqrt(sample_rate), so compare ratios across controllers.
"""
from __future__ import annotations

import numpy as np


# Table 1 of the paper (fault case 3, td = 0): mean |e| and the 2-norm of all error samples
# [rad], per law
PAPER_TABLE1 = {'pd_comp': {'mean': 0.0351, 'norm': 248.306},
                'pdsmc': {'mean': 0.0080, 'norm': 59.827}}


def tracking_metrics(t: np.ndarray, q: np.ndarray, q_des: np.ndarray) -> dict:
    e = np.asarray(q_des, float) - np.asarray(q, float)
    rate = (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 else float('nan')
    return {
        'sample_rate_hz': float(rate),
        'samples': int(len(t)),
        'mean_abs_error': float(np.mean(np.abs(e))),
        'norm_error': float(np.linalg.norm(e)),
        'rms_error': [float(v) for v in np.sqrt(np.mean(e * e, axis=0))],
        'max_abs_error': [float(v) for v in np.max(np.abs(e), axis=0)],
    }


def divergence_summary(diverged_at: float | None, duration: float) -> dict:
    return {'bounded': diverged_at is None,
            'diverged_at': None if diverged_at is None else float(diverged_at),
            'duration': float(duration)}


def first_detection(t: np.ndarray, f_hat: np.ndarray, threshold: float,
                    hold_time: float) -> float | None:
    """The observer's detection rule on a recorded estimate: the first time max|f_hat| stays
    above `threshold` for `hold_time` (the time it went above is returned)."""
    above = np.max(np.abs(np.asarray(f_hat).reshape(len(t), -1)), axis=1) > threshold
    since = None
    for ti, a in zip(t, above):
        if a and since is None:
            since = ti
        elif not a:
            since = None
        if since is not None and ti - since >= hold_time:
            return float(since)
    return None


def estimation_metrics(t: np.ndarray, f_hat: np.ndarray, t_true: np.ndarray,
                       f_true: np.ndarray, threshold: float = 1.0, hold_time: float = 0.1,
                       settle: float = 3.0, jump: float = 1.0) -> dict:
    """Fault estimate against the truth, both in the frame of the sample they refer to.

    rms_error over the whole run; detection_delay = first detection - true onset (first
    |f| > 0); max_error_after_convergence = largest |error| excluding `settle` seconds after
    the onset and after every jump of the true fault larger than `jump` (the printed case-3
    profile jumps at 50 s and 80 s).
    """
    t = np.asarray(t, float)
    f_hat = np.asarray(f_hat, float).reshape(len(t), -1)[:, 0]
    t_true = np.asarray(t_true, float)
    f_true = np.asarray(f_true, float).reshape(len(t_true), -1)[:, 0]
    if len(t) == 0 or len(t_true) == 0:
        return {'samples': int(len(t))}
    truth = np.interp(t, t_true, f_true)
    err = f_hat - truth
    nonzero = np.nonzero(np.abs(f_true) > 1e-9)[0]
    onset = float(t_true[nonzero[0]]) if len(nonzero) else None
    detected = first_detection(t, f_hat, threshold, hold_time)
    quiet = np.ones(len(t), bool)
    events = ([onset] if onset is not None else []) + [
        float(t_true[i + 1]) for i in np.nonzero(np.abs(np.diff(f_true)) > jump)[0]]
    for ev in events:
        quiet &= ~((t >= ev) & (t < ev + settle))
    amplitude = float(np.max(np.abs(f_true)))
    return {
        'samples': int(len(t)),
        'rms_error': float(np.sqrt(np.mean(err ** 2))),
        'rms_error_relative': float(np.sqrt(np.mean(err ** 2)) / amplitude) if amplitude else None,
        'true_onset': onset,
        'detected_at': detected,
        'detection_delay': (detected - onset) if detected is not None and onset is not None
        else None,
        'max_error_after_convergence': float(np.max(np.abs(err[quiet & (t >= (onset or 0.0))])))
        if np.any(quiet & (t >= (onset or 0.0))) else None,
        'settle_window_s': settle,
    }


def fault_jumps(t_true: np.ndarray, f_true: np.ndarray, jump: float = 5.0) -> list[float]:
    """Times [s] at which the true fault jumps by more than `jump` between two samples."""
    f = np.asarray(f_true, float)
    return [float(t_true[i + 1]) for i in np.nonzero(np.abs(np.diff(f)) > jump)[0]]


def jump_recovery(t: np.ndarray, q: np.ndarray, q_des: np.ndarray, jumps: list[float],
                  window: float = 10.0, tolerance: float = 0.05) -> list[dict]:
    """Per fault jump at t_j: the peak deviation max |q_des - q| over [t_j, t_j + window)
    (or the next jump) [rad], and the time from t_j until the deviation stays below
    `tolerance` [s] (None: not within the window)."""
    e = np.max(np.abs(np.asarray(q_des, float) - np.asarray(q, float)), axis=1)
    out = []
    for k, tj in enumerate(jumps):
        end = min(tj + window, jumps[k + 1] if k + 1 < len(jumps) else np.inf)
        m = (t >= tj) & (t < end)
        if not m.any():
            continue
        tt, ee = t[m], e[m]
        above = np.nonzero(ee >= tolerance)[0]
        settled = (0.0 if not len(above) else
                   None if above[-1] == len(ee) - 1 else float(tt[above[-1] + 1] - tj))
        out.append({'t': tj, 'peak_rad': float(ee.max()), 'reconverged_s': settled})
    return out


def model_metrics(t: np.ndarray, theta: np.ndarray, truth: np.ndarray,
                  tolerance: float = 0.02) -> dict:
    """The arm model a run held (or learnt) against the true arm: t (n,) sample times [s],
    theta (n, 9) the model's base parameters at those times (manip_model.identification:
    a1..a5 inertial, then friction), truth (n, 9) the true arm's. Inertial parameters: the
    largest relative error at the start and at the end, from when all are within
    `tolerance` for good (None: not by the end) and the largest after; friction: the largest
    absolute error at the end [N m s/rad, N m]."""
    theta, truth = np.asarray(theta, float), np.asarray(truth, float)
    rel = np.max(np.abs(theta[:, :5] - truth[:, :5]) / np.abs(truth[:, :5]), axis=1)
    out_of = np.nonzero(~(rel <= tolerance))[0]
    first = 0 if not len(out_of) else out_of[-1] + 1
    settled = first < len(rel)
    return {'relative_error_start': float(rel[0]), 'relative_error_end': float(rel[-1]),
            'tolerance': tolerance,
            'within_tolerance_from': float(t[first]) if settled else None,
            'max_relative_error_after': float(rel[first:].max()) if settled else None,
            'friction_error_end': float(np.max(np.abs(theta[-1, 5:] - truth[-1, 5:])))}


def delay_statistics(stamp: np.ndarray, log: np.ndarray) -> dict:
    """Receive time - sample stamp of a delayed topic [s]: what the relay imposed (plus the
    hop, and the recorder's clock resolution in sim time)."""
    d = np.asarray(log, float) - np.asarray(stamp, float)
    if d.size == 0:
        return {'samples': 0}
    return {'samples': int(d.size), 'mean': float(d.mean()), 'std': float(d.std()),
            'min': float(d.min()), 'p50': float(np.percentile(d, 50)),
            'p99': float(np.percentile(d, 99)), 'max': float(d.max())}


def run_summary(result) -> dict:
    """The summary of a reference-simulation run (ftc_analysis.result.SimResult): its
    scenario's main keys, tracking and stability, speed (ftc-sim, campaigns)."""
    scn = result.scenario
    return {
        'scenario': scn.name,
        'controller': scn['controller'], 'network': scn['network'],
        'fault_case': scn['plant']['fault_case'],
        'fault_case3_form': scn['plant']['fault_case3_form'],
        'fault_estimate': scn['fault_estimate'],
        'tracking': tracking_metrics(result.t, result.q, result.q_des),
        'stability': divergence_summary(result.diverged_at, scn['duration']),
        'real_time_factor': result.real_time_factor,
        'wall_time_s': result.wall_time,
        # a learning observer's step diagnoses: fault or model change (model.learn)
        **({'diagnosis': result.extras['diagnoses']} if 'diagnoses' in result.extras else {}),
    }
