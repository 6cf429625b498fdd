"""The fixed-horizon study's claim at its smallest size (``benchmarks/fixed_horizon.py``, δ/h = 2).

The exact answer is nonlocal: two plane waves of wavelength 2.5 δ with their closed-form load
``b = −L u`` (the LPS symbol), u prescribed on a 2δ collar around the body ``[0, 2δ]³``,
λ = 4, μ = 1.  The default ray rule's error to that answer is below local P1 FE's (the
answer of the other model, same b) by a measured factor (0.1106 against 0.2113 at δ/h = 2:
1.91×; the claim asks for 1.6×).  Mutation twins: the nonlocal matrix with its shear part
halved (error 0.458) or its dilatation dropped (0.275) fails the claim.  The shear part is
the matrix assembled with λ = μ (no dilatation form), so that ``K − K_s`` is the dilatation.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import nlfem

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import fixed_horizon as fh  # noqa: E402

#: the default rule's error must be this many times below local FE's (measured 1.91×)
FACTOR = 1.6
RATIO = 2.0


def _claim(err_nonlocal: float, err_local: float) -> bool:
    return FACTOR * err_nonlocal < err_local


@pytest.fixture(scope="module")
def study():
    prob = fh.Problem(RATIO)
    quad = nlfem.Quadrature()
    K = prob.nonlocal_rows(quad)
    K_shear = prob.nonlocal_rows(quad, lam=fh.MU, mu=fh.MU)     # λ = μ: the shear part alone
    loc = fh.Problem(RATIO, local=True)
    err_local = loc.errors(loc.solve(loc.local_matrix())[0])["err"]
    return prob, K, K_shear, err_local


def _err(prob, K) -> float:
    uh, _ = prob.solve(K)
    return prob.errors(uh)["err"]


def test_closed_form_load_is_the_nonlocal_operator():
    """The symbol's L u against the pointwise operator, and its local limit (rate δ²)."""
    chk = fh.check_symbol(points=1, rtol=1e-6)
    assert chk["rel_diff"] < 1e-6 and not chk["warnings"]
    k = fh.waves()[0][0]
    gaps = [np.abs(fh.symbol(k, d, fh.LAM, fh.MU) - fh.navier_symbol(k, fh.LAM, fh.MU)).max()
            for d in (0.04, 0.02)]
    assert abs(np.log2(gaps[0] / gaps[1]) - 2.0) < 0.05
    # at the study's δ the two symbols differ: local elasticity gives another answer
    M, N = fh.symbol(k, fh.DELTA, fh.LAM, fh.MU), fh.navier_symbol(k, fh.LAM, fh.MU)
    assert np.abs(M - N).max() > 0.1 * np.abs(N).max()


def test_default_rule_beats_local_fe_by_the_measured_factor(study):
    prob, K, _, err_local = study
    err = _err(prob, K)
    assert _claim(err, err_local), (err, err_local)
    # the same numbers as the stored study (rerun it when a change moves them)
    rows = json.loads(fh.JSON.read_text())["rows"] if fh.JSON.exists() else []
    for name, got in (("rays 4×8 (default)", err), (fh.LOCAL, err_local)):
        stored = [r["err"] for r in rows if r["method"] == name and r["ratio"] == RATIO]
        if stored:
            assert got == pytest.approx(stored[0], rel=1e-6), (name, got, stored[0])


def test_mutation_twin_shear_halved_fails_the_claim(study):
    prob, K, K_shear, err_local = study
    err = _err(prob, K - 0.5 * K_shear)
    assert not _claim(err, err_local), (err, err_local)


def test_mutation_twin_dilatation_dropped_fails_the_claim(study):
    prob, _, K_shear, err_local = study
    err = _err(prob, K_shear)
    assert not _claim(err, err_local), (err, err_local)
