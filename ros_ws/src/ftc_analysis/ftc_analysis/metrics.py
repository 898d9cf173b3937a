"""Metrics of a run from its sampled time series (arrays in, floats out; no ROS, no files).

Table 1 of the paper gives a "mean" and a "norm" of the tracking error without defining them
or the sample rate. Here, with e = qd - q sampled at `sample_rate` over both joints:
mean = mean of |e| over all samples and joints [rad]; norm = 2-norm of the stacked samples
[rad], which grows with sqrt(sample_rate), so compare ratios across controllers.
"""
from __future__ import annotations

import numpy as np


def tracking_metrics(t: np.ndarray, q: np.ndarray, qd: np.ndarray) -> dict:
    e = np.asarray(qd, float) - np.asarray(q, float)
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
