"""The live view (ftc_bringup.live_view) beside a lockstep run, seen by WebSocket clients that
speak the Foxglove WebSocket protocol themselves: what arrives is decoded with
the schema the server advertised by an independent CDR decoder (rosbags) and compared with
the run's bag; a client that drops its connection mid-run changes nothing for the graph."""
from __future__ import annotations

import json
import socket
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from ftc_analysis.bagdata import read_run
from ftc_analysis.scenario import from_dict
from ftc_analysis.sim import simulate
from ftc_bringup.foxglove_client import SUBPROTOCOLS, FoxgloveClient
from ftc_bringup.live import ARM_TF, DESCRIPTION, GHOST_PREFIX
from ftc_common.testing import node_executable

SCENARIO = {
    'name': 'live_case1', 'duration': 5.0,
    'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
    'plant': {'fault_case': 1, 'fault_time_shift': -27.0},
    'network': {'delay': 0.5},
    'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
    'fault_estimate': 'observer', 'observer': {'gains': 'paper'},
}
ASKED = ('/joint_states', '/fault_observer/fault_estimate')
MAX_RATE = 50.0  # [Hz] the live view's default per topic


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _decoder(channel: dict):
    """A CDR decoder for the advertised channel, built from its schema text alone."""
    from rosbags.typesys import get_typestore, Stores

    from ftc_bringup.bag import _types_from_schema
    assert channel['encoding'] == 'cdr' and channel['schemaEncoding'] == 'ros2msg'
    store = get_typestore(Stores.EMPTY)
    store.register(_types_from_schema(channel['schemaName'], channel['schema']))
    return lambda raw: store.deserialize_cdr(raw, channel['schemaName'])


@pytest.fixture(scope='module')
def live_run(tmp_path_factory):
    base = tmp_path_factory.mktemp('live')
    scenario = base / 'live_case1.yaml'
    scenario.write_text(yaml.safe_dump(SCENARIO))
    port = _free_port()
    url = f'ws://127.0.0.1:{port}'
    steady = FoxgloveClient(url, ASKED)
    leaving = FoxgloveClient(url, ('/joint_states', '/ftc_controller/command_stamped'),
                             drop_after=40)
    arm = FoxgloveClient(url, (ARM_TF, DESCRIPTION))
    for c in (steady, leaving, arm):
        c.start()
    proc = subprocess.run([node_executable('ftc_bringup', 'ftc-run'), str(scenario), '--out',
                           str(base / 'run'), '--live', str(port), '--no-report'],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for c in (steady, leaving, arm):
        c.join(timeout=30)
        assert c.error is None, c.error
        assert c.subprotocol == SUBPROTOCOLS[0]
    return {'steady': steady, 'leaving': leaving, 'arm': arm, 'run': base / 'run' / 'live_case1',
            'stdout': proc.stdout}


def test_what_arrives_is_the_bag_decoded_with_the_advertised_schema(live_run):
    c, run = live_run['steady'], live_run['run']
    assert c.messages, 'nothing arrived'
    topics = {c.channels[cid]['topic'] for cid, _, _ in c.messages}
    assert topics == set(ASKED)  # nothing from a topic not asked for
    bag = read_run(run / 'bag')
    js = bag.get('/joint_states')
    fault = bag.get('/fault_observer/fault_estimate')
    by_stamp = {int(round(s * 1e9)): i for i, s in enumerate(js.stamp)}
    f_by_stamp = {int(round(s * 1e9)): i for i, s in enumerate(fault.stamp)}
    counts = dict.fromkeys(ASKED, 0)
    last_stamp = dict.fromkeys(ASKED, -1)
    decoders = {cid: _decoder(c.channels[cid]) for cid in {m[0] for m in c.messages}}
    for cid, log_time, raw in c.messages:
        ch = c.channels[cid]
        m = decoders[cid](raw)
        stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
        assert stamp > last_stamp[ch['topic']], 'stamps out of order'
        last_stamp[ch['topic']] = stamp
        counts[ch['topic']] += 1
        if ch['topic'] == '/joint_states':
            i = by_stamp[stamp]
            assert list(m.name) == ['joint1', 'joint2']
            assert np.array_equal(m.position, js.position[i])
            assert np.array_equal(m.velocity, js.velocity[i])
            assert np.array_equal(m.effort, js.effort[i])
        else:  # N f_hat and the residual, the estimate the controller compensates, as recorded
            i = f_by_stamp[stamp]
            assert np.array_equal(m.effort, fault.effort[i])
            assert np.array_equal(m.position, fault.position[i])
            assert np.array_equal(m.effort, [m.effort[0]] * 2)  # N = [1, 1]^T
        # sim time: a message is logged at the plant time it was forwarded at, never before
        # its stamp (a sample is published at its own time, the estimate at the sample's)
        assert log_time >= stamp
    print(f'\nlive view: {counts} messages in {c.last_wall - c.first_wall:.1f} s wall, '
          f'{len(c.times)} time broadcasts')
    assert all(n >= 20 for n in counts.values()), counts
    # max_rate held: at most MAX_RATE a second of wall time per topic (+1 for the first)
    wall = c.last_wall - c.first_wall
    assert all(n <= MAX_RATE * wall + 2 for n in counts.values()), (counts, wall)
    # the server's time followed the plant's /clock
    assert c.times and all(b >= a for a, b in zip(c.times, c.times[1:]))
    assert 0 < c.times[-1] <= SCENARIO['duration'] * 1e9


def test_the_schema_is_the_one_in_the_bag(live_run):
    from mcap.reader import make_reader
    c, run = live_run['steady'], live_run['run']
    with open(next((run / 'bag').glob('*.mcap')), 'rb') as f:
        summary = make_reader(f).get_summary()
    bag_schema = {ch.topic: summary.schemas[ch.schema_id]
                  for ch in summary.channels.values()}
    for ch in c.channels.values():
        if ch['topic'] in bag_schema:
            s = bag_schema[ch['topic']]
            assert (ch['schemaName'], ch['schemaEncoding'], ch['schema']) == (
                s.name, s.encoding, s.data.decode())


def test_a_client_leaving_mid_run_changes_nothing(live_run):
    leaving, run = live_run['leaving'], live_run['run']
    assert len(leaving.messages) == 40  # it was there, and left while the run went on
    scn = from_dict(SCENARIO)
    sim = simulate(scn)
    js = read_run(run / 'bag').get('/joint_states')
    # no stall, no lost tick: every sample, and the numbers of the reference simulation
    assert len(js.stamp) == len(sim.t)
    assert np.array_equal(js.position[:, :2], sim.q)
    assert np.array_equal(js.effort[:, :2], sim.u)
    m = json.loads((run / 'run.json').read_text())
    assert m['status'] == 'completed'


def test_the_layout_reads_only_topics_the_run_recorded(live_run):
    """The installed Foxglove layout opens on this run's bag: every topic a panel or a user
    script reads is in it (user-script outputs, /studio_script/..., and the live view's own
    URDF and transforms of the 3D panel excepted)."""
    import re

    from ament_index_python.packages import get_package_share_directory

    from ftc_analysis.bagdata import open_bag
    text = (Path(get_package_share_directory('ftc_bringup')) / 'foxglove' / 'ftc.json').read_text()
    read = {t for t in re.findall(r'"(/[A-Za-z_][A-Za-z0-9_/]*)', text)
            if not t.startswith('/studio_script/') and t not in (ARM_TF, DESCRIPTION)}
    with open_bag(live_run['run'] / 'bag') as reader:
        recorded = {c.topic for c in reader.connections}
    assert {'/joint_states', '/ftc_controller/command_stamped', '/diagnostics'} <= read
    assert read <= recorded, read - recorded


def test_the_arm_is_drawn_from_pinocchios_forward_kinematics_of_each_sample(live_run):
    """The 3D panel's data: /robot_description is the paper's arm as a URDF, and each
    /live_view/arm_tf message holds the links' placements at the positions of the /joint_states
    sample of its stamp (the bag's), and the ghost's at q_des of that plant time. Checked
    against Pinocchio's own forward kinematics of the URDF sent, and against the planar arm's
    closed form (link 2 at l1 (cos q1, 0, sin q1), each link turned about -y by its angle)."""
    import pinocchio as pin

    from manip_model import SinusoidalTrajectory, TwoLinkArm
    from manip_model.urdf_arm import two_link_urdf
    c, run = live_run['arm'], live_run['run']
    topics = {c.channels[cid]['topic'] for cid, _, _ in c.messages}
    assert topics == {ARM_TF, DESCRIPTION}, topics
    decoders = {cid: _decoder(c.channels[cid]) for cid in {m[0] for m in c.messages}}
    decoded = [(c.channels[cid]['topic'], decoders[cid](raw)) for cid, _, raw in c.messages]
    urdfs = {m.data for t, m in decoded if t == DESCRIPTION}
    assert urdfs == {two_link_urdf(TwoLinkArm())}
    model = pin.buildModelFromXML(urdfs.pop())
    data = model.createData()
    js = read_run(run / 'bag').get('/joint_states')
    by_stamp = {int(round(s * 1e9)): i for i, s in enumerate(js.stamp)}
    traj, l1 = SinusoidalTrajectory(), TwoLinkArm().l1
    tfs = [m for t, m in decoded if t == ARM_TF]
    assert len(tfs) >= 20, len(tfs)

    def check(frames, prefix, q):
        pin.framesForwardKinematics(model, data, q)
        for link in ('link1', 'link2'):
            tf = frames[prefix + link].transform
            M = data.oMf[model.getFrameId(link)]
            p = [tf.translation.x, tf.translation.y, tf.translation.z]
            xyzw = [tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w]
            assert np.allclose(p, M.translation, atol=1e-12)
            assert np.allclose(pin.Quaternion(np.array(xyzw)).matrix(), M.rotation, atol=1e-12)
            angle = q[0] if link == 'link1' else q[0] + q[1]
            assert np.allclose(xyzw, [0.0, -np.sin(angle / 2), 0.0, np.cos(angle / 2)],
                               atol=1e-12) or np.allclose(
                xyzw, [0.0, np.sin(angle / 2), 0.0, -np.cos(angle / 2)], atol=1e-12)
        p2 = frames[prefix + 'link2'].transform.translation
        assert np.allclose([p2.x, p2.y, p2.z], [l1 * np.cos(q[0]), 0.0, l1 * np.sin(q[0])],
                           atol=1e-12)

    last, with_ghost = -1, 0
    for m in tfs:
        frames = {t.child_frame_id: t for t in m.transforms}
        stamps = {t.header.stamp.sec * 1_000_000_000 + t.header.stamp.nanosec
                  for t in m.transforms}
        assert len(stamps) == 1
        stamp = stamps.pop()
        assert stamp > last
        last = stamp
        # the ghost once the live view has heard the plant's time origin (/plant/origin)
        ghost = GHOST_PREFIX + 'link1' in frames
        with_ghost += ghost
        assert {t.header.frame_id for t in m.transforms} == (
            {'base_link', GHOST_PREFIX + 'base_link'} if ghost else {'base_link'})
        check(frames, '', js.position[by_stamp[stamp], :2])
        if ghost:
            check(frames, GHOST_PREFIX, traj.sample(stamp * 1e-9)[0])
    assert with_ghost >= 10 and with_ghost >= 0.5 * len(tfs), (with_ghost, len(tfs))
    wall = c.last_wall - c.first_wall
    assert len(tfs) <= MAX_RATE * wall + 2, (len(tfs), wall)
