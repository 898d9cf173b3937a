"""Where the installed nodes are."""
from __future__ import annotations

import os


def node_executable(package: str, executable: str) -> str:
    """The installed console script, where `ros2 run` looks: <prefix>/lib/<package>/<exe>."""
    from ament_index_python.packages import get_package_prefix
    return os.path.join(get_package_prefix(package), 'lib', package, executable)


def set_nice(pid: int, nice: int) -> str | None:
    """Set the nice value of process `pid` (0: this one); the reason when it cannot (below 0
    needs root or CAP_SYS_NICE), None when set. Set it before a node makes its threads (DDS,
    executor): they inherit it, and Linux nice values are per thread."""
    try:
        os.setpriority(os.PRIO_PROCESS, pid, nice)
    except OSError as exc:
        return exc.strerror
    return None


def stop_process(proc, timeout: float = 10.0) -> int:
    """SIGINT (what Ctrl-C sends a node: it shuts down cleanly), then SIGKILL after `timeout`
    seconds; returns the exit status."""
    return stop_processes([proc], timeout)[0]


def stop_processes(procs, timeout: float = 10.0) -> list[int]:
    """stop_process for several processes side by side: SIGINT to each at once, then SIGKILL
    to those still running `timeout` s later; their exit statuses, in order. A node spends
    most of its exit waiting (its spin's timeout, its readers' acknowledgements, the DDS
    participant's teardown), so a stage of nodes ends in about the time of its slowest."""
    import signal
    import subprocess
    import time
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    deadline = time.monotonic() + timeout
    for proc in procs:
        try:
            proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return [proc.returncode for proc in procs]
