"""The observer's parameters, once (ftc_common.paramspec): declarations, config, docs/parameters.md, and
the scenario's `observer` keys they come from."""
from __future__ import annotations

from ftc_common.model_arm import model_arm_params
from ftc_common.paramspec import Param, Spec, of_length

from .observer import ObserverGains
from .registry import DESIGNS, PLUGIN_PARAMS

SPEC = Spec('fault_observer', (
    Param('design', 'adaptive',
          "'adaptive': the paper's observer (5) + (10), positions only, gains from "
          "gains_source; 'certified': the extended-state observer on the measured state, "
          'certified to converge at certified_alpha for every q2 (fault_observer.certified); '
          "or a design of another package (fault_observer.registry)", choices=DESIGNS),
    Param('certified_alpha', 20.0, 'certified decay rate of [e; f - f_hat]', '1/s', 0.1, 1e3),
    Param('certified_bandwidth', 150.0, 'bandwidth of the certified design (> alpha)', '1/s',
          0.2, 1e4),
    Param('gain_scale', 1.0, 'certified design: its fault-row gain scaled by this (refused '
          'outside the range the certificate holds for)', '', 1e-3, 1e3),
    Param('jump_detection', False,
          'CUSUM on the momentum-balance fault measurement: on a detected jump the estimate '
          'moves to the new level at once (fault_observer.jump_detector)'),
    Param('jump_min', 6.0, 'smallest jump the detector is tuned for', 'N m', 1e-3, 1e6),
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
    Param('max_stamp_offset', 10.0,
          'a sample stamped further than this from the clock (future or past) is dropped and '
          'counted, never adopted; 0 = no bound (replaying a bag into a wall-clock observer)',
          's', 0.0, 1e10),
    Param('max_future_stamp', 0.1,
          'a sample stamped ahead of the clock by more than this is dropped and counted (clock '
          'skew between hosts, one sample period of the sim clock); 0 = no bound', 's', 0.0,
          1e10),
    Param('fault_distribution', [1.0, 1.0], 'N, 2 x p row-major'),
    Param('joint_names', ['joint1', 'joint2'], 'joints', check=of_length(2)),
    *model_arm_params(),
    Param('diagnostics_period', 1.0, '/diagnostics period', 's', 0.01, 3600.0),
    *PLUGIN_PARAMS,
))

# scenario `observer:` key -> parameter (the rest keep their names)
SCENARIO_KEYS = {'gains': 'gains_source', 'threshold': 'detection_threshold',
                 'hold_time': 'detection_hold_time'}
