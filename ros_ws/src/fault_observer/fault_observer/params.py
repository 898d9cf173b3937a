"""The observer's parameters, once (ftc_common.paramspec): declarations, config, README, and
the scenario's `observer` keys they come from."""
from __future__ import annotations

from ftc_common.paramspec import Param, Spec, of_length

from .observer import ObserverGains

SPEC = Spec('fault_observer', (
    Param('gains_source', 'paper',
          "'paper' (L, Ra of section 5.1), 'lmi' (solve (9) at start-up), or the path of a "
          'design-gains YAML file'),
    Param('gamma_a', ObserverGains.gamma_a, 'Gamma_a, the tuning rate of (10)', '', 1e-6, 1e9),
    Param('fmax', 50.0, 'projection bound ||f_hat|| <= fmax', 'N m', 1e-6, 1e9),
    Param('detection_threshold', 1.0, '|f_hat| above this ...', 'N m', 0.0, 1e9),
    Param('detection_hold_time', 0.1, '... for this long: fault detected', 's', 0.0, 3600.0),
    Param('lmi_gamma', 0.5, 'gamma of (9) when gains_source is lmi', '', 0.0, 1e6),
    Param('max_substep', 0.001, 'longest Euler step between two samples (y interpolated)', 's',
          1e-6, 1.0),
    Param('input_step', 0.001, "how long a sample's effort acts before the next command (the "
          'plant physics step)', 's', 0.0, 1.0),
    Param('fault_distribution', [1.0, 1.0], 'N, 2 x p row-major'),
    Param('joint_names', ['joint1', 'joint2'], 'joints', check=of_length(2)),
    Param('diagnostics_period', 1.0, '/diagnostics period', 's', 0.01, 3600.0),
))

# scenario `observer:` key -> parameter (the rest keep their names)
SCENARIO_KEYS = {'gains': 'gains_source', 'threshold': 'detection_threshold',
                 'hold_time': 'detection_hold_time'}
