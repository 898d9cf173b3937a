"""The live view's parameters, once (ftc_common.paramspec)."""
from __future__ import annotations

from ftc_common.paramspec import Param, Spec, of_length
from manip_model import SinusoidalTrajectory, TwoLinkArm

from .live import parse_topic_rates


def _check_rates(entries) -> str | None:
    try:
        parse_topic_rates(entries)
    except ValueError as exc:
        return str(exc)
    return None


SPEC = Spec('live_view', (
    Param('host', '127.0.0.1', 'address the Foxglove WebSocket server binds to (0.0.0.0: every '
          'interface)'),
    Param('port', 8765, "the server's TCP port (Foxglove's default; 0 = any free port, "
          'logged)', '', 0, 65535),
    Param('topics', [''], "topics offered to clients; [''] or empty = every topic in the graph "
          '(except /rosout, /parameter_events)'),
    Param('max_rate', 50.0, 'most messages forwarded per second of wall time on each topic '
          '(the newest at each period; 0 = every message)', 'Hz', 0.0, 1e6),
    Param('topic_max_rates', [''], "per-topic overrides of max_rate, 'TOPIC=HZ' each",
          check=_check_rates),
    Param('sim_time', False, "forward /clock as the server's time (Foxglove's timeline then "
          'follows the plant) and stamp forwarded messages with it instead of the wall clock'),
    Param('qos_depth', 100, 'history depth of the best-effort subscriptions of topics without '
          'a rate limit', '', 1, 100_000),
    Param('message_backlog', 1024, 'messages buffered per client; a slow client loses the '
          'oldest, never holds up the graph', '', 16, 1_000_000),
    Param('discovery_period', 0.5, 'graph polling period (new topics are offered to clients)',
          's', 0.01, 60.0),
    Param('diagnostics_period', 1.0, '/diagnostics period', 's', 0.01, 3600.0),
    Param('robot', '', "the arm to show in a 3D panel: '' = none, two_link = the paper's arm, "
          'a name of example-robot-data (panda, ur5) or a URDF path; offers /robot_description '
          'and /live_view/arm_tf (tf2_msgs/TFMessage: the links from the forward kinematics '
          'of robot_joint_states, and the desired pose under ghost/)'),
    Param('robot_link_lengths', [TwoLinkArm.l1, TwoLinkArm.l2],
          'two_link: the link lengths l1, l2', 'm', check=of_length(2)),
    Param('robot_joint_states', '/joint_states', 'the JointState topic the arm is drawn from'),
    Param('robot_joint_names', ['joint1', 'joint2'],
          "two_link: its joints' names (the plant's joint_names)", check=of_length(2)),
    Param('robot_ghost', True, 'also show the desired pose q_des(t) (the controller\'s '
          'sinusoids, at the sample\'s plant time) under the frame prefix ghost/'),
    Param('trajectory_amplitude', list(SinusoidalTrajectory.amplitude),
          "the ghost's q_des amplitudes (the controller's trajectory_amplitude)", 'rad',
          check=of_length(2)),
    Param('trajectory_omega', list(SinusoidalTrajectory.omega),
          "the ghost's q_des frequencies (the controller's trajectory_omega)", 'rad/s',
          check=of_length(2)),
))
