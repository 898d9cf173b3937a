"""The certified design kept on disk, so that a node or a simulation does not solve it again.

The solve (fault_observer.certified.design_certified) takes ~2 s plus ~3 s to import cvxpy,
and it is the same for the same arm, fault distribution and spec: every observer process of
every run would pay it at its start. A stored design is keyed on those inputs and on the
source of the modules that define it (an edit of the design or of the arm's equations makes
a new key), and it is trusted only through the same eigenvalue re-check a fresh solve passes
(certified.certified_design_of): a stored design that fails it, or a file that does not load,
is solved again and replaced.

Where: $FTC_CACHE_DIR/certified, else $XDG_CACHE_HOME/ftc/certified, else
~/.cache/ftc/certified. A directory that cannot be written only costs the solve.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from manip_model import TwoLinkArm
from manip_model import arm as _arm_module

from . import certified
from .certified import CertificateError, CertifiedDesign, CertifiedSpec


def cache_dir() -> Path:
    """The directory stored designs go to."""
    root = os.environ.get('FTC_CACHE_DIR')
    if not root:
        base = os.environ.get('XDG_CACHE_HOME') or Path.home() / '.cache'
        root = Path(base) / 'ftc'
    return Path(root) / 'certified'


def design_key(arm: TwoLinkArm, N: np.ndarray, spec: CertifiedSpec) -> str:
    """A hash of everything the design depends on: the inputs and the modules' source."""
    digest = hashlib.sha256()
    for module in (certified, _arm_module):
        digest.update(Path(module.__file__).read_bytes())
    digest.update(json.dumps({
        'arm': [float(v) for v in arm.params],
        'N': np.asarray(N, float).ravel().tolist(), 'N_shape': list(np.shape(N)),
        'spec': [spec.alpha, spec.bandwidth, spec.substep, spec.segments, spec.epsilon],
    }).encode())
    return digest.hexdigest()[:32]


def _load(path: Path, arm: TwoLinkArm, N: np.ndarray,
          spec: CertifiedSpec) -> CertifiedDesign | None:
    try:
        with np.load(path, allow_pickle=False) as z:
            L_bar, P = z['L_bar'], z['P']
            l2_gain, solve_time = float(z['l2_gain']), float(z['solve_time'])
            status = str(z['status'])
    except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile):
        return None
    verts, _ = certified.q2_vertices(arm, N, spec.segments)
    try:
        return certified.certified_design_of(L_bar, P, l2_gain, status, solve_time, verts,
                                             spec)
    except (CertificateError, ValueError):
        return None


def _store(path: Path, design: CertifiedDesign) -> None:
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix='.npz.tmp')
        with os.fdopen(fd, 'wb') as f:
            np.savez(f, L_bar=design.gains.L_bar, P=design.certificate.P,
                     l2_gain=design.certificate.l2_gain, solve_time=design.solve_time,
                     status=design.status)
        os.replace(tmp, path)  # atomic: a concurrent reader sees the old file or the new one
    except OSError:
        if tmp is not None and os.path.exists(tmp):
            os.unlink(tmp)  # (a full disk: no half-written file left behind)


def stored_design(arm: TwoLinkArm, N, spec: CertifiedSpec) -> CertifiedDesign:
    """The certified design of (arm, N, spec): from the store when a valid one is there, else
    solved (raising as design_certified does) and stored."""
    N = np.asarray(N, float).reshape(2, -1)
    path = cache_dir() / f'{design_key(arm, N, spec)}.npz'
    design = _load(path, arm, N, spec) if path.exists() else None
    if design is None:
        design = certified.design_certified(arm, N, spec)
        _store(path, design)
    return design
