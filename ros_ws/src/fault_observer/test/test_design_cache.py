"""The design store (fault_observer.design_cache): a stored design is the solved one to the
bit, is trusted only through the eigenvalue re-check, and anything else is solved again."""
from __future__ import annotations

import numpy as np
import pytest

from fault_observer import certified, design_cache
from fault_observer.certified import CertifiedSpec, check_certificate
from manip_model import TwoLinkArm

pytestmark = pytest.mark.slow  # (conftest.py) one certified design solved

ARM = TwoLinkArm()
N = np.ones((2, 1))
SPEC = CertifiedSpec()


@pytest.fixture(scope='module')
def solved():
    return certified.design_certified(ARM, N, SPEC)


@pytest.fixture
def store(tmp_path, monkeypatch, solved):
    """An empty store in tmp_path whose solver hands out `solved` and counts its calls."""
    monkeypatch.setenv('FTC_CACHE_DIR', str(tmp_path))
    calls = []

    def solve(arm, n, spec):
        calls.append(spec)
        return solved

    monkeypatch.setattr(certified, 'design_certified', solve)
    return calls


def _path():
    return design_cache.cache_dir() / f'{design_cache.design_key(ARM, N, SPEC)}.npz'


def test_a_stored_design_is_the_solved_one_and_needs_no_solve(store, solved):
    first = design_cache.stored_design(ARM, N, SPEC)
    assert len(store) == 1 and _path().exists()
    again = design_cache.stored_design(ARM, N, SPEC)
    assert len(store) == 1  # loaded, not solved
    np.testing.assert_array_equal(again.gains.L, solved.gains.L)
    np.testing.assert_array_equal(again.gains.Ra, solved.gains.Ra)
    np.testing.assert_array_equal(again.certificate.P, solved.certificate.P)
    assert again.certificate.kappa == first.certificate.kappa
    # and it certifies what the solved one does, off the design grid too
    chk = check_certificate(again.gains, again.certificate.P, SPEC.alpha,
                            np.linspace(-np.pi, np.pi, 97), ARM, N, SPEC.substep,
                            SPEC.bandwidth)
    assert chk.ok, chk.reason


def test_a_stored_design_that_fails_the_check_is_solved_again(store, solved):
    design_cache.stored_design(ARM, N, SPEC)
    with np.load(_path()) as z:
        fields = dict(z)
    fields['L_bar'] = 40.0 * fields['L_bar']  # poles far beyond the certified bandwidth
    with open(_path(), 'wb') as f:
        np.savez(f, **fields)
    d = design_cache.stored_design(ARM, N, SPEC)
    assert len(store) == 2
    np.testing.assert_array_equal(d.gains.L, solved.gains.L)
    with np.load(_path()) as z:  # and the bad one replaced
        np.testing.assert_array_equal(z['L_bar'], solved.gains.L_bar)


@pytest.mark.parametrize('damage', [b'', b'not a zip file', None])
def test_a_damaged_file_is_solved_again(store, damage):
    design_cache.stored_design(ARM, N, SPEC)
    raw = _path().read_bytes()
    _path().write_bytes(raw[: len(raw) // 2] if damage is None else damage)
    design_cache.stored_design(ARM, N, SPEC)
    assert len(store) == 2


def test_the_key_follows_every_input():
    keys = {design_cache.design_key(ARM, N, SPEC),
            design_cache.design_key(TwoLinkArm(m2=1.2), N, SPEC),
            design_cache.design_key(ARM, np.array([[1.0], [0.0]]), SPEC),
            design_cache.design_key(ARM, N, CertifiedSpec(alpha=15.0)),
            design_cache.design_key(ARM, N, CertifiedSpec(substep=5e-4))}
    assert len(keys) == 5


def test_an_unwritable_store_only_costs_the_solve(tmp_path, monkeypatch, solved):
    blocker = tmp_path / 'file'
    blocker.write_text('')
    monkeypatch.setenv('FTC_CACHE_DIR', str(blocker))  # cache_dir() under a file
    monkeypatch.setattr(certified, 'design_certified', lambda arm, n, spec: solved)
    d = design_cache.stored_design(ARM, N, SPEC)
    np.testing.assert_array_equal(d.gains.L, solved.gains.L)
