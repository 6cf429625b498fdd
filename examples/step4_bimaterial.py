"""Tutorial step 4: a bimaterial bar — plain LPS against local FE.

A bar ``[0, 2] × [0, 0.5]²`` made of a soft (x < 1) and a stiff (x > 1)
material is clamped in a layer at x = 0 and pulled by a prescribed
displacement in a layer at x = 2; the lateral surfaces are free.  The
scene is built as a Python dict (the same tables as
``examples/step4_bimaterial.toml``) and solved with :func:`nlfem.app.study.run`
for horizons δ = 1.5 h with h shrinking.  The script prints the relative
difference between the nonlocal and the local solution, on the whole bar and
on the extended interface Γ_δ = {x : dist(x, Γ) < δ}.

The paper shows that the *plain* LPS operator has no local limit at a
material interface; its interface model (eqs. interface_model, L*, L_Gamma)
fixes that.  :data:`VARIANTS` lists the models the script compares: the plain
LPS operator and the paper's interface model (``"alali-gunzburger"``, Γ = the
facets between the two subdomains); see ``docs/interfaces.md`` and
``docs/verification.md`` for why the published model does worse here.

Run ``python examples/step4_bimaterial.py --n 4 6 8``.
"""
from __future__ import annotations

import argparse

import numpy as np

from nlfem.app.scene import parse_scene
from nlfem.app.study import make_basis, run
from nlfem.norms import l2_error

#: model variants to compare
VARIANTS = ("plain", "alali-gunzburger")

SCENE = {
    "title": "bimaterial bar",
    "mesh": {"generator": "box_interface", "n": 4, "size": [2.0, 0.5, 0.5], "axis": "x",
             "position": 1.0, "names": ["soft", "stiff"]},
    "materials": {"soft": {"E": 1.0, "nu": 0.3}, "stiff": {"E": 4.0, "nu": 0.3}},
    "horizon": {"delta_over_h": 1.5},
    "constraints": {"layer": 2.0, "where": ["xmin", "xmax"],
                    "value": {"xmin": [0.0, 0.0, 0.0], "xmax": [0.02, 0.0, 0.0]}},
}


def solve_bar(n: int, variant: str = "plain") -> dict:
    """Solve the bar with ``n`` cells across; return errors on the bar and on Γ_δ."""
    data = dict(SCENE, mesh=dict(SCENE["mesh"], n=n), model={"variant": variant})
    res = run(parse_scene(data), progress=False, write=False)
    eb = make_basis(res.mesh, "P1", intorder=4)
    diff = res.u_nonlocal - res.u_local
    zero = lambda x: np.zeros_like(x)  # noqa: E731
    band = np.nonzero(res.gamma_delta)[0]
    rest = np.nonzero(~res.gamma_delta)[0]
    norm = l2_error(eb, res.u_local, zero)
    # mean axial displacement of the mid-plane x = 1 (the interface)
    on_gamma = np.isclose(res.mesh.p[0], 1.0)
    ux = res.u_local[res.basis.nodal_dofs[0]]
    ux_nl = res.u_nonlocal[res.basis.nodal_dofs[0]]
    return {"n": n, "h": res.h, "delta": res.delta, "variant": variant,
            "nnz": res.summary["nnz"],
            "rel_diff": l2_error(eb, diff, zero) / norm,
            "rel_diff_gamma": l2_error(eb, diff, zero, elements=band) / norm,
            "rel_diff_away": l2_error(eb, diff, zero, elements=rest) / norm,
            "ux_interface_local": float(ux[on_gamma].mean()),
            "ux_interface_nonlocal": float(ux_nl[on_gamma].mean()),
            "t_assemble": res.summary["times"]["assemble"]}


def main(ns=(4, 6), verbose: bool = True) -> dict:
    """All variants and sizes; returns ``{"rows": [...]}``."""
    rows = [solve_bar(n, v) for v in VARIANTS for n in ns]
    if verbose:
        print("bimaterial bar (soft | stiff, E ratio 4), pulled by 0.02 at x = 2")
        print(f"{'variant':>8} {'n':>3} {'delta':>7} {'nnz':>9} {'|u_nl-u_loc|/|u_loc|':>21} "
              f"{'on G_delta':>10} {'away':>9} {'u_x(G) nl':>10} {'u_x(G) loc':>10}")
        for r in rows:
            print(f"{r['variant']:>8} {r['n']:>3} {r['delta']:>7.4f} {r['nnz']:>9} "
                  f"{r['rel_diff']:>21.3e} {r['rel_diff_gamma']:>10.3e} "
                  f"{r['rel_diff_away']:>9.3e} {r['ux_interface_nonlocal']:>10.5f} "
                  f"{r['ux_interface_local']:>10.5f}")
    return {"rows": rows}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[4, 6, 8], help="cells across the bar")
    args = ap.parse_args()
    main(tuple(args.n))
