"""observer_node: the adaptive fault observer on the delayed joint states.

Subscribes `/joint_states_delayed`; publishes, each stamped with the time of the sample it
refers to (the delayed frame):
  ~/fault_estimate  sensor_msgs/JointState: names joint1, joint2; effort = N f_hat [N m], the
                    torque the fault puts on each joint; position = the residual y - C x_hat
                    [rad]. One message a sample: f_hat itself is N^+ effort (N has full
                    column rank), so no second topic carries it.
  ~/model           (learn_model) sensor_msgs/JointState: names a1..c2, the arm's base
                    parameters (manip_model.identification); position = theta, velocity =
                    its std, in their units
  ~/diagnosis       (learn_model) diagnostic_msgs/DiagnosticArray: one status per step the
                    identification saw, once its test told what it was (an actuator fault
                    or a model change: fault_observer.model_change), stamped with the
                    sample it was told at
and the detection status on /diagnostics. Behaviour is in fault_observer.runtime (the math in
fault_observer.observer), parameters in fault_observer.params.
"""
from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState

from ftc_common import lockstep
from ftc_common.diagnostics import WARN, DiagnosticsPublisher, status
from ftc_common.guard import CallbackGuard
from ftc_common.joint_state import parse_joint_state_cdr
from ftc_common.liveliness import PeerWatch
from ftc_common.params import declare_spec
from ftc_common.qos import LOSSLESS_QOS, OUTPUT_QOS
from ftc_common.spin import run_node
from ftc_common.stamps import ns_to_stamp
from ftc_common.throttle import Throttled

from .model_change import DIAGNOSIS_NAMES, diagnosis_values
from .params import SPEC
from .runtime import ObserverRuntime


class ObserverNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('fault_observer', **kwargs)
        p = declare_spec(self, SPEC)
        self.runtime = ObserverRuntime(p)
        self.observer, self.N, self.counters = (self.runtime.observer, self.runtime.N,
                                                self.runtime.counters)
        self._names = list(p['joint_names'])
        self.guard = CallbackGuard(self)
        self._warn_dropped = Throttled(self.get_logger().warn)
        self._warn_design = Throttled(self.get_logger().error)
        self._said_all_dropped = False
        self._watch = PeerWatch(self, '/joint_states_delayed')  # samples lost by DDS
        # raw: a sample is read from its bytes, so a flood of bad ones costs no messages
        sub = self.create_subscription(JointState, '/joint_states_delayed',
                                       self.guard(self._on_sample), LOSSLESS_QOS, raw=True,
                                       event_callbacks=self._watch.callbacks)
        self._pub_est = self.create_publisher(JointState, '~/fault_estimate', OUTPUT_QOS)
        self._msg_est = JointState(name=self._names)
        self._pub_model = self._msg_model = self._pub_diagnosis = None
        if self.runtime.identifier is not None:
            from diagnostic_msgs.msg import DiagnosticArray
            from manip_model.identification import THETA_NAMES
            self._pub_model = self.create_publisher(JointState, '~/model', OUTPUT_QOS)
            self._msg_model = JointState(name=list(THETA_NAMES))
            self._pub_diagnosis = self.create_publisher(DiagnosticArray, '~/diagnosis',
                                                        OUTPUT_QOS)
            self._diagnosed = 0
        self._lockstep = p['lockstep']
        if self._lockstep:
            lockstep.Participant(self, lambda: sub.get_publisher_count() >= 1)
        # in lockstep its time is the newest sample's stamp (it reads no /clock)
        self._newest_ns = 0
        self._diag = DiagnosticsPublisher(self, self._diagnostics, p['diagnostics_period'],
                                          (lambda: self._newest_ns) if self._lockstep else None)
        self.get_logger().info(f"fault observer: gains {p['gains_source']}, Gamma_a "
                               f"{p['gamma_a']:g}, fmax {p['fmax']:g}")

    def _on_sample(self, data: bytes) -> None:
        parsed = parse_joint_state_cdr(data, self._names)
        resets, failed = self.observer.resets, self.counters['plugin_errors']
        reason = (self.runtime.drop(parsed) if isinstance(parsed, str) else
                  self.runtime.on_sample(parsed[0] * 1e-9, parsed[1], parsed[2],
                                         now=None if self._lockstep else
                                         self.get_clock().now().nanoseconds * 1e-9))
        if reason:
            self._warn_dropped(f'dropped sample: {reason}')
            if not self._said_all_dropped and (nothing := self.runtime.all_dropped()):
                self._said_all_dropped = True
                self.get_logger().error(nothing)
            return
        self._newest_ns = parsed[0]
        if self.observer.resets != resets:
            self.get_logger().warn('observer state went non-finite: reset to the sample')
        if self.counters['plugin_errors'] != failed:
            self._warn_design(f"{self.counters['last_plugin_error']}; the estimate holds its "
                              f"last value ({self.counters['plugin_errors']} samples so far)")
        stamp, m = ns_to_stamp(parsed[0]), self._msg_est
        m.header.stamp = stamp
        m.effort = [float(v) for v in self.N @ self.observer.f_hat]
        m.position = [float(v) for v in self.observer.residual]
        self._pub_est.publish(m)
        if self._pub_model is not None:
            m = self._msg_model
            m.header.stamp = stamp
            m.position = [float(v) for v in self.runtime.theta]
            m.velocity = [float(v) for v in self.runtime.theta_std]
            self._pub_model.publish(m)
            if len(self.runtime.diagnoses) > self._diagnosed:
                self._publish_diagnoses(stamp)

    def _publish_diagnoses(self, stamp) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        new = self.runtime.diagnoses[self._diagnosed:]
        self._diagnosed = len(self.runtime.diagnoses)
        msg = DiagnosticArray(status=[status(DIAGNOSIS_NAMES[d.kind], WARN, d.describe(),
                                             diagnosis_values(d), hardware_id='fault_observer')
                                      for d in new])
        msg.header.stamp = stamp
        self._pub_diagnosis.publish(msg)
        for d in new:
            self.get_logger().warn(d.describe())

    def taken(self) -> int:
        """Samples read so far, used or dropped (ftc_common.spin.drain reads the input to its
        end on a stop)."""
        return self.counters['samples'] + self.counters['dropped']

    def _diagnostics(self):
        level, message, values = self.runtime.health()
        if self.guard.total:
            level, message = max(level, 1), f'callback errors: {self.guard.last}'
        yield status('fault_observer', level, message,
                     {**values, 'callback_errors': self.guard.total,
                      'samples_lost': self._watch.lost},
                     hardware_id='fault_observer')


def main(args=None) -> int:
    return run_node(ObserverNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
