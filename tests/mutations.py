"""Mutations of a model's nonlocal part, for the twin tests of issue 29 (not a test module).

A check that claims the accuracy of a nonlocal model must fail when the model is made
wrong.  The helpers here make it wrong in the ways issue 29 §1 lists, on the *input* of
the model (the nonlocal matrix ``K`` that enters it, or the extra form an interface
variant adds), never on the check:

* ``scale``: ``K → s K`` (or the form ``K_Γ → s K_Γ``) for ``s`` in :data:`SCALES`;
* ``drop``: the rows of some scalar dofs of ``K`` (or of the form) set to zero, i.e. that
  row's nonlocal part dropped (for a row-replacing model, ``K_s[i] − (K_s − K_loc)[i] P``
  then becomes ``K_loc[i] P``: the local row on the fit);
* ``swap``: two materials exchanged (``λ ↔ μ`` of a homogeneous medium, or the two sides
  of an interface), in the nonlocal part only.

:func:`assert_twin` runs the check on the true model and on every mutation and asserts
that the first is inside the tolerance and every other one outside it; it returns the
measured values (printed with ``pytest -s``; the values are quoted in the docstrings of
the twins and in the report of issue 29).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

#: the scale factors of the nonlocal part that every twin tries (issue 29 §1)
SCALES = (0.0, 0.5, 2.0, -1.0)


def rows_of(scalar_dofs) -> np.ndarray:
    """The vector rows ``3 g + k`` of scalar dofs ``g``."""
    g = np.atleast_1d(np.asarray(scalar_dofs, dtype=np.int64))
    return (3 * g[:, None] + np.arange(3)).ravel()


def zero_rows(K, scalar_dofs) -> sp.csr_matrix:
    """``K`` with the rows of ``scalar_dofs`` (all three components) set to zero."""
    keep = np.ones(K.shape[0])
    keep[rows_of(scalar_dofs)] = 0.0
    return (sp.diags(keep) @ sp.csr_matrix(K)).tocsr()


def scale_rows(K, scalar_dofs, s: float) -> sp.csr_matrix:
    """``K`` with the rows of ``scalar_dofs`` multiplied by ``s`` (the others kept)."""
    d = np.ones(K.shape[0])
    d[rows_of(scalar_dofs)] = s
    return (sp.diags(d) @ sp.csr_matrix(K)).tocsr()


def mutations(K, drop, build=None, extra=None) -> dict:
    """``{name: model}`` for ``K → s K`` (``s`` in :data:`SCALES`) and the rows ``drop`` zeroed.

    ``build(K_mutated)`` turns the mutated nonlocal matrix into the model's matrix (default:
    the matrix itself); ``extra`` adds further ``{name: model}`` (a material swap).
    """
    build = build or (lambda A: A)
    out = {f"K x {s:g}": build(s * sp.csr_matrix(K)) for s in SCALES}
    drop = np.atleast_1d(drop)
    name = f"rows of dof {drop.tolist()}" if drop.size <= 3 else f"rows of {drop.size} dofs"
    out[name + " dropped"] = build(zero_rows(K, drop))
    out.update(extra or {})
    return out


def assert_twin(check, true_model, mutated: dict, tol: float) -> dict:
    """``check(true_model) <= tol`` and ``check(m) > tol`` for every mutated model ``m``.

    Returns ``{"true": value, name: value, ...}`` (also printed).
    """
    values = {"true": float(check(true_model))}
    for name, m in mutated.items():
        values[name] = float(check(m))
    print("\nmutation twin (tol %.3g): " % tol
          + ", ".join(f"{k}: {v:.3g}" for k, v in values.items()))
    assert values["true"] <= tol, values
    caught = {k: v > tol for k, v in values.items() if k != "true"}
    assert all(caught.values()), {k: values[k] for k, ok in caught.items() if not ok}
    return values
