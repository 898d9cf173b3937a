"""Where each node of a graph runs (`ftc-run --hosts NODE=HOST,...`), and a two-host test bed
of Linux network namespaces. ROS-free; the parsing and the command lines are pure.

A HOST is the local machine (`localhost`, every node not placed), an existing network
namespace of this machine (its node runs under `ip netns exec HOST`), or a real machine,
reached with ssh (ftc-run then prints what to run there, `--print-commands`). Across hosts the
graph talks Fast DDS over UDP/IP: `multihost_env` adds what that needs to a graph's
environment.

`TestHosts` makes two namespaces joined by a veth pair (a private /24, multicast routed over
the veth so Fast DDS's discovery leaves by it), can cut and restore that link, and removes it
all on exit; `netns_support()` says whether that is possible here and, if not, why.
"""
from __future__ import annotations

import os
import re
import secrets
import shlex
import shutil
import subprocess
from dataclasses import dataclass
from typing import Iterable, Mapping

LOCAL = 'localhost'
# the nodes a placement may name (live_view only exists in a run with --live)
PLACEABLE = ('plant', 'relay', 'fault_observer', 'ftc_controller', 'recorder', 'live_view')
# a namespace name, a host name or address, optionally user@: nothing a shell or ssh would
# read as something else (a leading '-' would be an ssh option)
_HOST_RE = re.compile(r'[A-Za-z0-9_.:@%\[\]][A-Za-z0-9_.:@%\[\]-]*')
# the environment a node needs from its graph, wherever it runs (ftc_bringup.runner.graph_env
# sets the DDS ones; FTC_* choose e.g. the executor); FTC_ROOT is this checkout's, not theirs
DDS_KEYS = ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS',
            'FASTDDS_BUILTIN_TRANSPORTS', 'FASTRTPS_DEFAULT_PROFILES_FILE', 'RMW_IMPLEMENTATION')


def parse_placement(text: str, nodes: Iterable[str] = PLACEABLE) -> dict[str, str]:
    """{node: host} from 'NODE=HOST,...' (only the nodes named; `host_of` gives the others'
    host). ValueError with the reason for an unknown node, a node placed twice, an entry that
    is not NODE=HOST or a host name that is not one."""
    known = tuple(nodes)
    placement: dict[str, str] = {}
    for entry in text.split(','):
        entry = entry.strip()
        if not entry:
            continue  # 'a=x,,b=y' or a trailing comma: nothing placed there
        node, sep, host = (s.strip() for s in entry.partition('='))
        if not sep or not node or not host:
            raise ValueError(f'--hosts: {entry!r} is not NODE=HOST')
        if node not in known:
            raise ValueError(f'--hosts: unknown node {node!r} (nodes: {", ".join(known)})')
        if node in placement:
            raise ValueError(f'--hosts: {node} placed twice ({placement[node]} and {host})')
        if not _HOST_RE.fullmatch(host):
            raise ValueError(f'--hosts: {host!r} is not a host name, address or namespace')
        placement[node] = host
    return placement


def host_of(placement: Mapping[str, str] | None, node: str) -> str:
    """The host of `node`: as placed, else the local machine."""
    return (placement or {}).get(node, LOCAL)


def hosts_in_order(placement: Mapping[str, str] | None, nodes: Iterable[str]) -> list[str]:
    """The distinct hosts of `nodes`, in the order their first node comes."""
    return list(dict.fromkeys(host_of(placement, n) for n in nodes))


def list_namespaces() -> set[str]:
    """The network namespaces of this machine (`ip netns list`); empty without `ip`."""
    if shutil.which('ip') is None:
        return set()
    r = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True)
    # lines are 'NAME' or 'NAME (id: N)'
    return {line.split()[0] for line in r.stdout.splitlines() if line.strip()}


@dataclass(frozen=True)
class HostKinds:
    """How each host of a placement is reached: `namespaces` run under `ip netns exec`,
    `remote` are real machines (ssh), the rest is this machine's own network."""
    namespaces: frozenset[str]
    remote: frozenset[str]

    def prefix(self, host: str) -> list[str]:
        """The argv prefix that runs a command on `host` from here ([] locally); ValueError
        for a real machine (nothing is started there: its commands are printed)."""
        if host in self.namespaces:
            return ['ip', 'netns', 'exec', host]
        if host in self.remote:
            raise ValueError(f'{host} is neither this machine nor one of its network '
                             'namespaces; ftc-run --print-commands prints what to run there')
        return []


def classify(placement: Mapping[str, str] | None, namespaces: Iterable[str]) -> HostKinds:
    """Sort the hosts of `placement` by `namespaces` (those of this machine)."""
    ns = set(namespaces)
    hosts = set((placement or {}).values()) - {LOCAL}
    return HostKinds(frozenset(hosts & ns), frozenset(hosts - ns))


def multihost_env(env: Mapping[str, str], placement: Mapping[str, str] | None,
                  nodes: Iterable[str]) -> dict[str, str]:
    """`env` for a graph spread over hosts: UDPv4 only and SUBNET discovery whatever env says.
    LOCALHOST discovery would never leave the loopback interface, and shared memory (which
    Fast DDS adds under SUBNET unless told UDPv4) would carry the traffic of two namespaces of
    one machine past the link under test. One host: `env` unchanged."""
    out = dict(env)
    if len(hosts_in_order(placement, nodes)) > 1:
        out.update({'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4',
                    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'})
    return out


def exported_env(env: Mapping[str, str]) -> dict[str, str]:
    """What a command line must set for a node to join the graph of `env`: the DDS keys set,
    the FTC_* switches but FTC_ROOT, and ROS_DOMAIN_ID always (default 0)."""
    out = {'ROS_DOMAIN_ID': env.get('ROS_DOMAIN_ID', '0')}
    out.update({k: env[k] for k in DDS_KEYS if env.get(k)})
    out.update({k: v for k, v in sorted(env.items())
                if k.startswith('FTC_') and k not in ('FTC_ROOT', 'FTC_DDS_PROFILE')})
    return out


def peer_address(host: str) -> str:
    """The address DDS reaches an ssh host by: its name without any `user@`."""
    return host.rpartition('@')[2]


@dataclass(frozen=True)
class NodeCommand:
    """One node as a command line: `argv` (executable, --ros-args, --params-file FILE)."""
    node: str
    host: str
    argv: tuple[str, ...]


def shell_commands(commands: list[NodeCommand], env: Mapping[str, str], kinds: HostKinds,
                   root: str, static_peers: bool = False) -> list[str]:
    """The shell lines that start `commands` by hand, grouped per host under a '# host: nodes'
    comment, the plant last (it waits for its peers): on this machine or in its namespaces
    they run from here (after `source scripts/env.sh`); on a real machine through ssh, in the
    checkout at `root` there (same path as here, set up with scripts/setup.sh), after copying
    the node's params file to the same path. `static_peers`: each host is told the others in
    ROS_STATIC_PEERS (for networks that block multicast; real machines only: ValueError if a
    node is on 'localhost' or in a namespace, which the others cannot reach by that name).
    ssh -t: Ctrl-C there reaches the node as SIGINT, so it shuts down cleanly (the recorder
    closes its bag)."""
    variables = exported_env(env)
    hosts = list(dict.fromkeys(c.host for c in commands))
    if static_peers and not set(hosts) <= kinds.remote:
        raise ValueError("--static-peers: place every node on a real machine by a name or "
                         "address the others reach it by (not 'localhost' nor a namespace)")
    # the plant's host last, the plant last on it: it starts the run once the others joined
    hosts.sort(key=lambda h: any(c.node == 'plant' and c.host == h for c in commands))
    lines: list[str] = []
    for host in hosts:
        mine = sorted((c for c in commands if c.host == host), key=lambda c: c.node == 'plant')
        where = ('' if host in kinds.remote else ' (as root, from this checkout after '
                 'source scripts/env.sh)' if host in kinds.namespaces else
                 ' (from this checkout after source scripts/env.sh)')
        lines.append(f'# {host}: {" ".join(c.node for c in mine)}{where}')
        host_vars = dict(variables)
        if static_peers:
            others = [peer_address(h) for h in hosts if h != host]
            if others:
                host_vars['ROS_STATIC_PEERS'] = ';'.join(others)
        assign = [f'{k}={v}' for k, v in host_vars.items()]
        if host in kinds.remote:
            files = [c.argv[c.argv.index('--params-file') + 1] for c in mine
                     if '--params-file' in c.argv]
            for d in sorted({os.path.dirname(f) for f in files}):
                here = [f for f in files if os.path.dirname(f) == d]
                lines.append(f'ssh {host} {shlex.quote("mkdir -p " + shlex.quote(d))} && '
                             f'scp {shlex.join(here)} {host}:{shlex.quote(d + "/")}')
            for c in mine:
                # the login shell there is bash (scripts/env.sh is bash)
                remote = (f'cd {shlex.quote(root)} && source scripts/env.sh && '
                          f'exec {shlex.join(["env", *assign, *c.argv])}')
                lines.append(f'ssh -t {host} {shlex.quote(remote)}')
        else:
            for c in mine:
                lines.append(shlex.join([*kinds.prefix(host), 'env', *assign, *c.argv]))
    return lines


# -- a two-host test bed of network namespaces --------------------------------------------------

def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    r = subprocess.run(['ip', *args], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {r.stderr.strip() or r.returncode}")
    return r


def netns_support() -> str | None:
    """None if network namespaces joined by veth can be made here, else why not (for a test's
    skip): root, `ip`, and a probe namespace with a veth pair in it."""
    if os.geteuid() != 0:
        return 'network namespaces need root'
    if shutil.which('ip') is None:
        return 'no `ip` command (iproute2)'
    probe = f'ftcprobe{secrets.token_hex(4)}'
    r = _ip('netns', 'add', probe, check=False)
    if r.returncode != 0:
        return f'cannot create a network namespace: {r.stderr.strip()}'
    try:
        r = subprocess.run(['ip', 'netns', 'exec', probe, 'ip', 'link', 'add', 'p0', 'type',
                            'veth', 'peer', 'name', 'p1'], capture_output=True, text=True)
        if r.returncode != 0:
            return f'cannot create a veth pair: {r.stderr.strip()}'
    finally:
        _ip('netns', 'del', probe, check=False)
    return None


class TestHosts:
    """Two network namespaces, `a` and `b`, joined by a veth pair: `a` at 10.231.0.1/24,
    `b` at 10.231.0.2/24, each with its loopback up and multicast routed over the veth (Fast
    DDS's discovery is multicast). Names are unique per instance, so runs never collide; the
    addresses are private to the pair. `cut()` / `restore()` take the link down and up on both
    ends. On exit, even after an error, processes left in them are killed and both are
    deleted (with the veth)."""

    __test__ = False  # not a pytest test class, whatever its name
    SUBNET = '10.231.0'
    MULTICAST = '224.0.0.0/4'

    def __init__(self) -> None:
        tag = secrets.token_hex(3)
        self.a, self.b = f'ftc{tag}a', f'ftc{tag}b'
        self.veth = {self.a: f'vth{tag}a', self.b: f'vth{tag}b'}  # <= 15 chars (IFNAMSIZ)
        self.address = {self.a: f'{self.SUBNET}.1', self.b: f'{self.SUBNET}.2'}
        self._made: list[str] = []

    def _in(self, ns: str, *args: str) -> None:
        _ip('-n', ns, *args)

    def __enter__(self) -> TestHosts:
        try:
            for ns in (self.a, self.b):
                _ip('netns', 'add', ns)
                self._made.append(ns)
                self._in(ns, 'link', 'set', 'lo', 'up')
            _ip('link', 'add', self.veth[self.a], 'netns', self.a, 'type', 'veth',
                'peer', 'name', self.veth[self.b], 'netns', self.b)
            for ns in (self.a, self.b):
                self._in(ns, 'addr', 'add', f'{self.address[ns]}/24', 'dev', self.veth[ns])
            self.restore()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def restore(self) -> None:
        """Link up on both ends, and the multicast route again: the kernel drops the routes
        of a link that goes down, and only the address's own /24 comes back by itself."""
        for ns in (self.a, self.b):
            self._in(ns, 'link', 'set', self.veth[ns], 'up')
            self._in(ns, 'route', 'replace', self.MULTICAST, 'dev', self.veth[ns])

    def cut(self) -> None:
        """Link down on both ends: nothing passes either way until `restore()`."""
        for ns in (self.a, self.b):
            self._in(ns, 'link', 'set', self.veth[ns], 'down')

    def pids(self, ns: str) -> list[int]:
        r = _ip('netns', 'pids', ns, check=False)
        return [int(p) for p in r.stdout.split()]

    def __exit__(self, *exc) -> None:
        import signal
        for ns in reversed(self._made):
            # only what runs in a namespace of ours: started by whoever used it
            for pid in self.pids(ns):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            _ip('netns', 'del', ns, check=False)  # takes its veth end, and so the pair
        self._made.clear()
