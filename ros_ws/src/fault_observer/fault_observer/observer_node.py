"""observer_node: the adaptive fault observer on the delayed joint states.

Subscribes `/joint_states_delayed`; publishes, each stamped with the time of the sample it
refers to (the delayed frame):
  ~/fault_estimate  sensor_msgs/JointState: names joint1, joint2; effort = N f_hat [N m]
  ~/fault           sensor_msgs/JointState: names fault1..p; effort = f_hat itself
  ~/residual        sensor_msgs/JointState: names joint1, joint2; position = y - C x_hat [rad]
and the detection status on /diagnostics. The math is in fault_observer.observer.
"""
from __future__ import annotations

import math

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState

from ftc_common.diagnostics import OK, WARN, DiagnosticsPublisher, status
from ftc_common.params import declare
from ftc_common.qos import LOSSLESS_QOS, STATE_QOS
from ftc_common.spin import run_node
from ftc_common.joint_state import parse_joint_state
from manip_model import ModelError

from .lmi import DesignError, LMIInputs, design
from .observer import FAULT_DETECTED, SATURATED, FaultObserver, ObserverGains

GAIN_SOURCES = ('paper', 'lmi')


class ObserverNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('fault_observer', **kwargs)
        source = declare(self, 'gains_source', 'paper',
                         "'paper' (L, Ra of section 5.1), 'lmi' (solve (9) at start-up), or "
                         'the path of a design-gains YAML file', read_only=True)
        gamma_a = declare(self, 'gamma_a', 1000.0, 'Gamma_a, the tuning rate of (10)',
                          read_only=True, min_value=1e-6, max_value=1e9)
        fmax = declare(self, 'fmax', 50.0, 'projection bound ||f_hat|| <= fmax [N m]',
                       read_only=True, min_value=1e-6, max_value=1e9)
        threshold = declare(self, 'detection_threshold', 1.0,
                            '|f_hat| above this [N m] ...', read_only=True, min_value=0.0,
                            max_value=1e9)
        hold = declare(self, 'detection_hold_time', 0.1, '... for this long [s]: fault',
                       read_only=True, min_value=0.0, max_value=3600.0)
        lmi_gamma = declare(self, 'lmi_gamma', 0.5, 'gamma of (9) when gains_source is lmi',
                            read_only=True, min_value=0.0, max_value=1e6)
        substep = declare(self, 'max_substep', 0.001,
                          'longest Euler step between two samples [s]', read_only=True,
                          min_value=1e-6, max_value=1.0)
        input_step = declare(self, 'input_step', 0.001,
                             "how long a sample's effort acts before the next command [s] "
                             '(the plant physics step)', read_only=True, min_value=0.0,
                             max_value=1.0)
        N = declare(self, 'fault_distribution', [1.0, 1.0], 'N, 2 x p row-major',
                    read_only=True)
        self._names = list(declare(self, 'joint_names', ['joint1', 'joint2'], 'joints',
                                   read_only=True))
        period = declare(self, 'diagnostics_period', 1.0, '/diagnostics period [s]',
                         read_only=True, min_value=0.01, max_value=3600.0)
        try:
            self.N = np.reshape(N, (2, -1))
            if source == 'paper':
                gains = ObserverGains(gamma_a=gamma_a)
            elif source == 'lmi':
                d = design(LMIInputs.for_arm(N=self.N, gamma=lmi_gamma))
                gains = ObserverGains(L=d.L, Ra=d.Ra, gamma_a=gamma_a)
            else:
                from .design_gains import load_gains
                L, Ra = load_gains(source)
                gains = ObserverGains(L=L, Ra=Ra, gamma_a=gamma_a)
            self.observer = FaultObserver(N=self.N, gains=gains, fmax=fmax,
                                          threshold=threshold, hold_time=hold,
                                          max_substep=substep, input_step=input_step)
        except (ModelError, DesignError, ValueError) as exc:
            raise ValueError(f'invalid observer parameter: {exc}') from exc
        self._source = source
        self.counters = {'samples': 0, 'dropped': 0, 'last_drop_reason': ''}
        self._last_stamp = -math.inf
        self.create_subscription(JointState, '/joint_states_delayed', self._on_sample,
                                 LOSSLESS_QOS)
        self._pub_est = self.create_publisher(JointState, '~/fault_estimate', STATE_QOS)
        self._pub_f = self.create_publisher(JointState, '~/fault', STATE_QOS)
        self._pub_res = self.create_publisher(JointState, '~/residual', STATE_QOS)
        p = self.N.shape[1]
        self._msg_est = JointState(name=self._names)
        self._msg_f = JointState(name=[f'fault{i + 1}' for i in range(p)])
        self._msg_res = JointState(name=self._names)
        self._diag = DiagnosticsPublisher(self, self._diagnostics, period)
        self.get_logger().info(f'fault observer: gains {source}, Gamma_a {gamma_a:g}, '
                               f'fmax {fmax:g}')

    def _on_sample(self, msg: JointState) -> None:
        parsed = parse_joint_state(msg, self._names)
        if not isinstance(parsed, str) and parsed[0] <= self._last_stamp:
            parsed = 'stamp not after the previous one'
        if isinstance(parsed, str):
            self.counters['dropped'] += 1
            self.counters['last_drop_reason'] = parsed
            self.get_logger().warn(f'dropped sample: {parsed}', throttle_duration_sec=1.0)
            return
        t, x, u = parsed
        self._last_stamp = t
        resets = self.observer.resets
        f_hat = self.observer.update(t, x[:2], u)
        if self.observer.resets != resets:
            self.get_logger().warn('observer state went non-finite: reset to the sample')
        self.counters['samples'] += 1
        stamp = msg.header.stamp
        self._msg_est.header.stamp = stamp
        self._msg_est.effort = [float(v) for v in self.N @ f_hat]
        self._pub_est.publish(self._msg_est)
        self._msg_f.header.stamp = stamp
        self._msg_f.effort = [float(v) for v in f_hat]
        self._pub_f.publish(self._msg_f)
        self._msg_res.header.stamp = stamp
        self._msg_res.position = [float(v) for v in self.observer.residual]
        self._pub_res.publish(self._msg_res)

    def _diagnostics(self):
        det = self.observer.detection
        level = WARN if det.status in (FAULT_DETECTED, SATURATED) or self.counters['dropped'] \
            else OK
        yield status('fault_observer', level, det.status, {
            **self.counters, 'status': det.status,
            'fault_onset': '' if det.onset is None else f'{det.onset:.6f}',
            'f_hat': ' '.join(f'{v:.4f}' for v in self.observer.f_hat),
            'residual': ' '.join(f'{v:.3e}' for v in self.observer.residual),
            'resets': self.observer.resets, 'gaps': self.observer.gaps,
            'gains_source': self._source,
        }, hardware_id='fault_observer')


def main(args=None) -> int:
    return run_node(ObserverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
