"""Where the installed nodes are."""
from __future__ import annotations

import os


def node_executable(package: str, executable: str) -> str:
    """The installed console script, where `ros2 run` looks: <prefix>/lib/<package>/<exe>."""
    from ament_index_python.packages import get_package_prefix
    return os.path.join(get_package_prefix(package), 'lib', package, executable)
