"""Placing nodes on hosts (ftc_bringup.hosts, ftc-run --hosts): the placement refused with the
reason, and the command lines ftc-run prints for namespaces and real machines. Nothing here
creates a namespace or starts a node (tests/test_two_hosts.py does)."""
from __future__ import annotations

import os
import shlex
from pathlib import Path

import pytest
import yaml

from ftc_bringup import hosts as hostlib
from ftc_bringup.hosts import (LOCAL, HostKinds, NodeCommand, classify, exported_env, host_of,
                               multihost_env, parse_placement, shell_commands)

NODES = ('plant', 'relay', 'fault_observer', 'ftc_controller', 'recorder')
SCENARIO = {'name': 'hosts_case1', 'duration': 2.0,
            'rates': {'physics': 1000.0, 'publish': 200.0, 'control': 200.0},
            'plant': {'fault_case': 1}, 'network': {'delay': 0.1},
            'controller': {'type': 'pdsmc', 'delay_compensation': 'predictor'},
            'fault_estimate': 'oracle'}


def test_a_placement_is_parsed_and_unplaced_nodes_stay_here():
    p = parse_placement(' plant=robot, relay=robot ,fault_observer=ubuntu@10.0.0.2,')
    assert p == {'plant': 'robot', 'relay': 'robot', 'fault_observer': 'ubuntu@10.0.0.2'}
    assert host_of(p, 'plant') == 'robot' and host_of(p, 'recorder') == LOCAL
    assert host_of(None, 'plant') == LOCAL and parse_placement('') == {}
    assert parse_placement('live_view=pc') == {'live_view': 'pc'}


@pytest.mark.parametrize('text, reason', [
    ('plannt=robot', "unknown node 'plannt'"),
    ('plant=a,relay=b,plant=c', 'plant placed twice'),
    ('plant', 'is not NODE=HOST'),
    ('plant=', 'is not NODE=HOST'),
    ('=robot', 'is not NODE=HOST'),
    ('plant=-oProxyCommand=x', 'is not a host name'),
    ('plant=two words', 'is not a host name'),
    ("plant=a';rm", 'is not a host name'),
])
def test_a_bad_placement_is_refused_with_the_reason(text, reason):
    with pytest.raises(ValueError, match=reason):
        parse_placement(text)


def test_nodes_other_than_those_named_are_unknown():
    with pytest.raises(ValueError, match="unknown node 'live_view'"):
        parse_placement('live_view=pc', nodes=NODES)


def test_hosts_are_namespaces_remote_machines_or_here():
    kinds = classify({'plant': 'nsA', 'relay': 'robot', 'recorder': LOCAL}, {'nsA', 'other'})
    assert kinds == HostKinds(frozenset({'nsA'}), frozenset({'robot'}))
    assert kinds.prefix('nsA') == ['ip', 'netns', 'exec', 'nsA'] and kinds.prefix(LOCAL) == []
    with pytest.raises(ValueError, match='robot is neither this machine'):
        kinds.prefix('robot')


def test_a_spread_graph_talks_udp_with_subnet_discovery():
    env = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'X': '1'}
    spread = multihost_env(env, {'plant': 'nsA'}, NODES)
    assert spread == {'X': '1', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
                      'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4'}
    # all on one host (here, or every node in the same namespace): untouched
    assert multihost_env(env, None, NODES) == env
    assert multihost_env(env, dict.fromkeys(NODES, 'nsA'), NODES) == env


def test_the_exported_environment_is_the_graphs():
    env = {'ROS_DOMAIN_ID': '7', 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4', 'FTC_EXECUTOR': 'events',
           'FTC_ROOT': '/here', 'HOME': '/root', 'ROS_STATIC_PEERS': ''}
    assert exported_env(env) == {'ROS_DOMAIN_ID': '7', 'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4',
                                 'FTC_EXECUTOR': 'events'}
    assert exported_env({}) == {'ROS_DOMAIN_ID': '0'}


def _commands(placement: dict[str, str]) -> list[NodeCommand]:
    return [NodeCommand(n, host_of(placement, n),
                        (f'/ck/ros_ws/install/x/lib/x/{n}_node', '--ros-args', '--params-file',
                         f'/out/scn/params/{n}.yaml')) for n in NODES]


def test_namespace_lines_run_each_node_under_ip_netns_exec():
    placement = {'plant': 'nsA', 'relay': 'nsA', 'fault_observer': 'nsB',
                 'ftc_controller': 'nsB', 'recorder': 'nsB'}
    lines = shell_commands(_commands(placement), {'ROS_DOMAIN_ID': '5'},
                           classify(placement, {'nsA', 'nsB'}), '/ck')
    assert [line for line in lines if line.startswith('#')] == [
        '# nsB: fault_observer ftc_controller recorder (as root, from this checkout after '
        'source scripts/env.sh)',
        '# nsA: relay plant (as root, from this checkout after source scripts/env.sh)']
    argv = [shlex.split(line) for line in lines if not line.startswith('#')]
    # the plant last: it starts the run once the others have joined
    assert all(a[:3] == ['ip', 'netns', 'exec'] and a[4] == 'env' for a in argv)
    assert argv[-1] == ['ip', 'netns', 'exec', 'nsA', 'env', 'ROS_DOMAIN_ID=5',
                        '/ck/ros_ws/install/x/lib/x/plant_node', '--ros-args', '--params-file',
                        '/out/scn/params/plant.yaml']
    assert [a[3] for a in argv] == ['nsB'] * 3 + ['nsA'] * 2


def test_real_machines_get_ssh_lines_with_their_params_files():
    placement = {'plant': 'robot', 'relay': 'robot', 'fault_observer': 'me@pc',
                 'ftc_controller': 'me@pc', 'recorder': 'me@pc'}
    env = {'ROS_DOMAIN_ID': '3', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    lines = shell_commands(_commands(placement), env, classify(placement, ()), '/ck',
                           static_peers=True)
    copy = [line for line in lines if ' && scp ' in line]
    assert copy == ["ssh me@pc 'mkdir -p /out/scn/params' && scp "
                    '/out/scn/params/fault_observer.yaml /out/scn/params/ftc_controller.yaml '
                    '/out/scn/params/recorder.yaml me@pc:/out/scn/params/',
                    "ssh robot 'mkdir -p /out/scn/params' && scp /out/scn/params/relay.yaml "
                    '/out/scn/params/plant.yaml robot:/out/scn/params/']
    runs = [shlex.split(line) for line in lines if line.startswith('ssh -t ')]
    assert [r[2] for r in runs] == ['me@pc'] * 3 + ['robot'] * 2
    # the remote shell's command: into the checkout, the install space, then the node
    remote = shlex.split(runs[-1][3])
    assert remote[:8] == ['cd', '/ck', '&&', 'source', 'scripts/env.sh', '&&', 'exec', 'env']
    assert remote[8:] == ['ROS_DOMAIN_ID=3', 'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET',
                          'ROS_STATIC_PEERS=pc', '/ck/ros_ws/install/x/lib/x/plant_node',
                          '--ros-args', '--params-file', '/out/scn/params/plant.yaml']
    assert 'ROS_STATIC_PEERS=robot' in shlex.split(runs[0][3])
    # without --static-peers, none (unless the environment has one)
    plain = shell_commands(_commands(placement), env, classify(placement, ()), '/ck')
    assert not any('ROS_STATIC_PEERS' in line for line in plain)


def test_static_peers_need_every_node_on_a_named_machine():
    with pytest.raises(ValueError, match='--static-peers: place every node'):
        shell_commands(_commands({'plant': 'robot'}), {}, classify({'plant': 'robot'}, ()),
                       '/ck', static_peers=True)


def test_ftc_run_prints_the_commands_and_starts_nothing(tmp_path, capsys):
    from ftc_bringup.runner import main
    scenario = tmp_path / 'scn.yaml'
    scenario.write_text(yaml.safe_dump(SCENARIO))
    out = tmp_path / 'out'
    placement = ('plant=robot,relay=robot,fault_observer=me@pc,ftc_controller=me@pc,'
                 'recorder=me@pc')
    assert main([str(scenario), '--out', str(out), '--hosts', placement, '--print-commands',
                 '--static-peers']) == 0
    printed = capsys.readouterr().out.splitlines()
    d = out / 'hosts_case1'
    assert not (d / 'bag').exists() and not (d / 'logs').exists()  # nothing ran
    started = {}
    for line in printed:
        if line.startswith('ssh -t '):
            argv = shlex.split(shlex.split(line)[3])
            pfile = Path(argv[argv.index('--params-file') + 1])
            node = yaml.safe_load(pfile.read_text())
            started[next(iter(node))] = (shlex.split(line)[2], argv)
    assert {n: h for n, (h, _) in started.items()} == {
        'plant': 'robot', 'relay': 'robot', 'fault_observer': 'me@pc',
        'ftc_controller': 'me@pc', 'recorder': 'me@pc'}
    plant = started['plant'][1]
    assert Path(plant[plant.index('--ros-args') - 1]).name == 'plant_node'
    assert {'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET', 'FASTDDS_BUILTIN_TRANSPORTS=UDPv4',
            'ROS_STATIC_PEERS=pc'} <= set(plant)
    assert any(a.startswith('FASTRTPS_DEFAULT_PROFILES_FILE=') for a in plant)
    # the params files at absolute paths, as every host reads them at the same path
    params = yaml.safe_load((d / 'params' / 'plant.yaml').read_text())
    assert params['plant']['ros__parameters']['run_status_file'] == str(
        d.resolve() / 'plant_status.json')
    # and the bag fetched back from the recorder's machine
    assert printed[-1] == f'# then: scp -r me@pc:{d.resolve() / "bag"} {d.resolve()}/ && ' \
        f'ftc-report {out.resolve()}'


@pytest.mark.parametrize('argv, reason', [
    (['--hosts', 'plant=robot'], 'robot: not a network namespace here'),
    (['--hosts', 'plant=robot,plant=pc'], 'plant placed twice'),
    (['--hosts', 'live_view=pc'], 'live_view is placed, but runs only with --live'),
    (['--print-commands'], '--print-commands and --static-peers go with --hosts'),
    (['--hosts', 'plant=robot', '--static-peers'], '--static-peers goes with --print-commands'),
])
def test_ftc_run_refuses_with_a_one_line_reason(tmp_path, capsys, argv, reason):
    from ftc_bringup.runner import main
    scenario = tmp_path / 'scn.yaml'
    scenario.write_text(yaml.safe_dump(SCENARIO))
    assert main([str(scenario), '--out', str(tmp_path / 'out'), *argv]) == 2
    err = capsys.readouterr().err
    assert reason in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'out').exists()


def test_the_graph_without_hosts_is_todays(tmp_path):
    from ftc_bringup.runner import Graph, graph_env
    params = {**{n: {} for n in NODES}, 'recorder': {'output': str(tmp_path / 'bag')}}
    g = Graph(tmp_path, params, {'ROS_DOMAIN_ID': '9'})
    assert g.env == graph_env({'ROS_DOMAIN_ID': '9'})
    assert all(p == [] for p in g._prefix.values())
    with pytest.raises(ValueError, match='robot is neither this machine'):
        Graph(tmp_path, params, {}, hosts={'plant': 'robot'})


def test_no_namespace_support_is_said_with_the_reason(monkeypatch):
    monkeypatch.setattr(hostlib.os, 'geteuid', lambda: 1000)
    assert hostlib.netns_support() == 'network namespaces need root'
    monkeypatch.setattr(hostlib.os, 'geteuid', lambda: 0)
    monkeypatch.setattr(hostlib.shutil, 'which', lambda name: None)
    assert 'no `ip` command' in hostlib.netns_support()
    assert hostlib.list_namespaces() == set()


def test_the_control_path_runs_at_its_nice_value_and_the_recorder_does_not(tmp_path,
                                                                           monkeypatch):
    """Graph(nice=...) renices the nodes it names as it starts them (ftc-run --wall-clock: the
    control path at CONTROL_PATH_NICE); a machine that refuses (no root) logs it and runs on."""
    import ftc_bringup.runner as runner
    from ftc_bringup.system import CONTROL_PATH_NICE, control_path
    from ftc_analysis.scenario import from_dict
    stand_in = tmp_path / 'node'
    stand_in.write_text('#!/bin/sh\nexec sleep 30\n')
    stand_in.chmod(0o755)
    monkeypatch.setattr(runner, 'node_executable', lambda package, exe: str(stand_in))
    params = {**{n: {} for n in NODES}, 'recorder': {'output': str(tmp_path / 'bag')}}
    path = control_path(from_dict({'fault_estimate': 'observer'}))
    assert set(path) == {'plant', 'relay', 'ftc_controller', 'fault_observer'}
    assert 'fault_observer' not in control_path(from_dict({'fault_estimate': 'oracle'}))
    lines = []
    g = runner.Graph(tmp_path, params, {}, nice=dict.fromkeys(path, CONTROL_PATH_NICE),
                     log=lines.append)
    try:
        g.start_all()
        nice = {n: os.getpriority(os.PRIO_PROCESS, p.pid) for n, p in g.procs.items()}
    finally:
        for p in g.procs.values():
            p.kill()
            p.wait()
    base = os.getpriority(os.PRIO_PROCESS, 0)
    if os.geteuid() == 0:
        assert {n: nice[n] for n in path} == dict.fromkeys(path, CONTROL_PATH_NICE), nice
        assert lines == []
    assert nice['recorder'] == base

    def refuse(*args):
        raise PermissionError(1, 'Operation not permitted')
    monkeypatch.setattr(runner.os, 'setpriority', refuse)
    g = runner.Graph(tmp_path, params, {}, nice={'plant': -10}, log=lines.append)
    try:
        g.start('plant')
        assert g.procs['plant'].poll() is None  # it runs, at the default priority
    finally:
        g.procs['plant'].kill()
        g.procs['plant'].wait()
    assert lines and 'cannot set nice -10' in lines[-1], lines
