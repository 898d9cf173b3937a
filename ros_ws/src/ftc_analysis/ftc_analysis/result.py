"""What a reference-simulation run gives: its time series and how it ended (ftc_analysis.sim,
ftc_analysis.fastloop). Pure."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .scenario import Scenario


@dataclass
class SimResult:
    """Time series at the publish rate. Units: s, rad, rad/s, N m."""

    scenario: Scenario
    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    q_des: np.ndarray
    u: np.ndarray
    fault_torque: np.ndarray
    f_hat: np.ndarray
    diverged_at: float | None
    wall_time: float
    extras: dict = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        simulated = self.t[-1] + (self.t[1] - self.t[0] if len(self.t) > 1 else 0.0)
        return simulated / self.wall_time if self.wall_time > 0 else math.inf

    def save_npz(self, path: str) -> None:
        np.savez_compressed(path, t=self.t, q=self.q, dq=self.dq, q_des=self.q_des, u=self.u,
                            fault_torque=self.fault_torque, f_hat=self.f_hat,
                            diverged_at=np.nan if self.diverged_at is None else self.diverged_at)
