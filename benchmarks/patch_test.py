"""Patch-test convergence table (issue 2, "Must show" 2 and 3).

Cubic manufactured solution u, body force b = −N u (Navier operator, λ = 1.5,
μ = 1), u prescribed on every dof whose basis function reaches into the 2δ
layer around the unit-cube body (mesh = body + layer, interior vertices
jittered by 0.2 h so that the mesh is not translation invariant).  L² error on
the body, against the exact u; local scikit-fem P1 on the same mesh for
reference.  Rows: fixed δ, δ = 2h and 3h (rays vs the crude indicator rule),
small horizons δ = h/2, h, and P2 against P1.

    python benchmarks/patch_test.py            # writes the table to stdout
    python benchmarks/patch_test.py --write    # and to docs/patch_test.md
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))


def rows():
    from test_assembly import _patch

    plan = [("fixed δ = 0.25", "rays", 1, lambda n: 0.25 * n, (4, 8, 12)),
            ("δ = 2h", "rays", 1, lambda n: 2.0, (4, 6, 8, 12)),
            ("δ = 2h", "indicator", 1, lambda n: 2.0, (4, 6, 8, 12)),
            ("δ = 3h", "rays", 1, lambda n: 3.0, (4, 6, 8)),
            ("δ = 3h", "indicator", 1, lambda n: 3.0, (4, 6, 8)),
            ("δ = h/2", "rays", 1, lambda n: 0.5, (4, 8, 12)),
            ("δ = h", "rays", 1, lambda n: 1.0, (4, 8, 12)),
            ("fixed δ = 0.25, P2", "rays", 2, lambda n: 0.25 * n, (3, 4))]
    for label, strategy, degree, ratio, ns in plan:
        prev = None
        for n in ns:
            r = _patch(n, ratio(n), degree=degree, jitter=0.2, strategy=strategy)
            rate = "" if prev is None else f"{np.log(prev[0] / r['err']) / np.log(n / prev[1]):.2f}"
            prev = (r["err"], n)
            yield (f"| {label} | {strategy} | P{degree} | {n} | {r['h']:.4f} | {r['N']} | "
                   f"{r['err']:.4e} | {rate} | {r['local']:.4e} | {r['err'] / r['local']:.2f} | "
                   f"{r['nodal']:.2e} |")


def consistency_rows():
    from test_assembly import _consistency_residual
    yield ("| δ/h | body cells | rays: $\\lVert (K\\, I u - F)_{\\mathrm{free}}\\rVert / \\lVert F_{\\mathrm{free}}\\rVert$ | indicator: same |\n"
           "|---|---|---|---|")
    for ratio in (1.0, 2.0, 3.0):
        for n in (4, 6):
            yield (f"| {ratio:g} | {n} | {_consistency_residual(n, ratio, 'rays'):.2e} | "
                   f"{_consistency_residual(n, ratio, 'indicator'):.2e} |")


HEAD = ("| case | strategy | element | body cells | h | dofs | L² error (body) | rate | "
        "local FE L² error | nonlocal/local | max nodal error |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    out = [HEAD]
    print(HEAD, flush=True)
    for line in rows():
        print(line, flush=True)
        out.append(line)
    out.append("\n## Consistency on the structured mesh (cubic u, λ = 1.5, μ = 1)\n\n"
               "On a translation-invariant mesh the ray rule reproduces $a(u, \\varphi_i) = a_h(I u, \\varphi_i)$ "
               "to round-off; the indicator rule carries an O(1) defect that does not shrink "
               "when δ ∝ h (it converges to a different local operator).\n")
    for line in consistency_rows():
        print(line, flush=True)
        out.append(line)
    if a.write:
        with open(os.path.join(HERE, "..", "docs", "patch_test.md"), "w") as f:
            f.write("# Patch-test convergence\n\nProduced by `python benchmarks/patch_test.py "
                    "--write`. " + __doc__.split("\n\n")[1].replace("\n", " ") + "\n\n")
            f.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
