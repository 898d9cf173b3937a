"""The observer's parameters, once (ftc_common.paramspec): declarations, config, docs/parameters.md, and
the scenario's `observer` keys they come from."""
from __future__ import annotations

from ftc_common.model_arm import model_arm_params
from ftc_common.paramspec import Param, Spec, of_length
from manip_model.identification import IdentifierSettings

from .model_change import StepSettings
from .observer import ObserverGains
from .registry import DESIGNS, PLUGIN_PARAMS

#: the identification's settings (manip_model.identification.IdentifierSettings, whose
#: defaults these are), declared as `identification.<name>`: (doc, unit, max)
IDENTIFICATION = {
    'lam': ('bandwidth of the filter on the momentum equation (no velocity is differentiated)',
            '1/s', 1e3),
    'theta_drift': ("how fast the arm's parameters may change: a relative random walk", '1/sqrt(s)',
                    1.0),
    'fault_drift': ("the fault's random walk beside them", 'N m/sqrt(s)', 1e3),
    'noise': ('equation error of the filtered momentum equation (sensor noise through it)', 'N m',
              1e3),
    'max_relative_std': ("the parameters move only while the last excitation_window's samples "
                         'alone determine them to this relative std', '', 1e9),
    'excitation_window': ('the window of that excitation test', 's', 1e3),
    'prior': ("relative std of the model's parameters before any sample", '', 1e3),
    'jump_gate': ('an innovation beyond this (squared, normalised) is a fault that jumped: '
                  "the fault takes it, the arm's parameters hold", '', 1e9),
    'jump_std': ("the fault's std opened by such a jump", 'N m', 1e6),
    'jump_hold': ("how long the arm's parameters hold after such a jump", 's', 1e3),
    'settled_std': ("the inertial parameters' relative std below which the learned model is "
                    'settled: until then the jump detector raises no alarm (what a moving '
                    "model leaves unexplained is the model's)", '', 1.0),
}


def settings_params(settings: type, prefix: str, table: dict) -> tuple[Param, ...]:
    """The fields of a settings dataclass as parameters `<prefix><name>`, its defaults
    theirs: table {name: (doc, unit, max)}, each > 0."""
    d = settings()
    return tuple(Param(f'{prefix}{name}', float(getattr(d, name)), doc, unit, 1e-12, top)
                 for name, (doc, unit, top) in table.items())


def settings_of(settings: type, prefix: str, table: dict, p: dict):
    """The settings dataclass of a resolved parameter set (settings_params' inverse)."""
    return settings(**{name: p[f'{prefix}{name}'] for name in table})


def identifier_settings(p: dict) -> IdentifierSettings:
    return settings_of(IdentifierSettings, 'identification.', IDENTIFICATION, p)


#: the step test's settings (fault_observer.model_change.StepSettings, whose defaults these
#: are), declared as `step_<name>`: (doc, unit, max)
STEP_TEST = {
    'window': ('learn_model: how long after a step of the identification its samples are '
               'fitted as a fault and as a payload, to tell which it was', 's', 60.0),
    'ratio': ("the payload fit's residual over the fault fit's at or below which the step "
              "is the arm's (a model change), not an actuator fault", '', 1.0),
    'min_torque': ('the smallest fitted step reported (N m at the joints)', 'N m', 1e6),
    'max_gap': ('a longer interval between samples ends the test undecided', 's', 10.0),
}


def step_settings(p: dict) -> StepSettings:
    return settings_of(StepSettings, 'step_', STEP_TEST, p)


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
    Param('jump_window', 1, 'samples the momentum measurement is averaged over before the '
          'CUSUM: with noisy velocities, a window of w samples lowers its noise w times and '
          'delays a jump by w samples (1: each sample alone)', '', 1, 1000),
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
    Param('lockstep', False,
          "a participant of the plant's lockstep (ftc_common.lockstep): the samples' stamps "
          'are its time, so it reads no /clock (run it with use_sim_time false) and bounds a '
          'stamp only by the previous one'),
    Param('fault_distribution', [1.0, 1.0], 'N, 2 x p row-major'),
    Param('joint_names', ['joint1', 'joint2'], 'joints', check=of_length(2)),
    *model_arm_params(),
    Param('learn_model', False,
          "identify the arm online (manip_model.identification: its base parameters, friction "
          'and the fault beside them) and run the observer on the learned model; published on '
          '~/model for the controller (model_source observer)'),
    *settings_params(IdentifierSettings, 'identification.', IDENTIFICATION),
    *settings_params(StepSettings, 'step_', STEP_TEST),
    Param('diagnostics_period', 1.0, '/diagnostics period', 's', 0.01, 3600.0),
    *PLUGIN_PARAMS,
))

# scenario `observer:` key -> parameter (the rest keep their names)
SCENARIO_KEYS = {'gains': 'gains_source', 'threshold': 'detection_threshold',
                 'hold_time': 'detection_hold_time'}
