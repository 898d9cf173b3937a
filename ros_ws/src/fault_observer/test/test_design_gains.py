"""design-gains: the certified design and the paper check print their figures; gains or
Gamma_a that break the certificate are refused with exit status 2 and one line."""
from __future__ import annotations

import pytest
import yaml

from fault_observer.design_gains import load_certified, main


def _one_refusal(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith('design-gains: refused: ')
    return err


@pytest.mark.slow
def test_check_paper_prints_the_critical_gamma_a(capsys):
    assert main(['--check-paper']) == 0
    out = capsys.readouterr().out
    assert 'critical Gamma_a 1435.36' in out and 'slowest mode at Gamma_a 1000: -1.4597' in out
    assert main(['--check-paper', '--gamma-a', '3000']) == 2
    assert 'critical Gamma_a 1435.4' in _one_refusal(capsys)


def test_certified_design_file_and_refusals(tmp_path, capsys):
    path = tmp_path / 'certified.yaml'
    assert main(['--design', 'certified', '--no-range', '--out', str(path)]) == 0
    out = capsys.readouterr().out
    assert 'certified: alpha 20 1/s' in out and 'off-grid check' in out
    data = yaml.safe_load(path.read_text())
    assert data['design'] == 'certified' and len(data['L']) == 4 and len(data['Ra'][0]) == 4
    gains, spec = load_certified(str(path))
    assert gains.gamma_a == 1.0 and spec.alpha == 20.0
    assert main(['--check', str(path)]) == 0
    capsys.readouterr()
    assert main(['--check', str(path), '--gamma-a', '10']) == 2
    assert 'Euler spectral radius' in _one_refusal(capsys)
    assert main(['--design', 'certified', '--no-range', '--gamma-a', '0.2']) == 2
    assert 'frozen-q2 pole' in _one_refusal(capsys)
    assert main(['--design', 'certified', '--gamma-a', '-1']) == 2
    _one_refusal(capsys)
    bad = tmp_path / 'paper.yaml'
    bad.write_text('L: [[1, 0]]\nRa: [[1, 0]]\n')
    assert main(['--check', str(bad)]) == 2
    assert 'not a certified gains file' in _one_refusal(capsys)
