"""Tutorial step 7: local–nonlocal coupling — the nonlocal model only near the interface.

The bimaterial bar of tutorial 4, made twice as long (``[0, 4] × [0, 0.5]²``,
soft for x < 2, stiff for x > 2), clamped at x = 0 and pulled at x = 4.  The
scene (``examples/step7_coupling.toml``) says ``[model] region = { near_interface
= "2delta" }``: the LPS rows are used for the dofs of the elements within 2δ of
the interface, scikit-fem's local elasticity everywhere else, spliced together
(:mod:`nlfem.coupling`).  The script solves the coupled scene and the same scene
fully nonlocal, prints the region's share, the assembly times and the
differences, and with ``--figure PATH`` draws the region and the error across
the coupling surfaces.

Run ``python examples/step7_coupling.py --figure docs/img/coupling_bar.png``.
"""
from __future__ import annotations

import argparse
import copy
import os
import tomllib
from pathlib import Path

import numpy as np

from nlfem.app.scene import parse_scene
from nlfem.app.study import make_basis, run
from nlfem.norms import l2_error

HERE = Path(os.path.dirname(os.path.abspath(__file__)))


def scene_dict() -> dict:
    """The tables of ``step7_coupling.toml``."""
    with open(HERE / "step7_coupling.toml", "rb") as f:
        return tomllib.load(f)


def solve_both(n: int = 4) -> dict:
    """The coupled and the fully nonlocal run of the scene (``n`` cells across the bar)."""
    sc = scene_dict()
    sc["mesh"]["n"] = n
    coupled = run(parse_scene(sc, base_dir=HERE), progress=False, write=False)
    full_sc = copy.deepcopy(sc)
    full_sc["model"] = {}
    full = run(parse_scene(full_sc, base_dir=HERE), progress=False, write=False,
               mesh=coupled.mesh)
    eb = make_basis(coupled.mesh, "P1", intorder=4)
    zero = lambda x: np.zeros_like(x)  # noqa: E731
    d_nl_loc = l2_error(eb, full.u_nonlocal - full.u_local, zero)
    c = coupled.summary["coupling"]
    return {"coupled": coupled, "full": full, "share": c["nonlocal_share"],
            "assembled_share": c["assembled_share"],
            "t_coupled": coupled.summary["times"]["assemble"],
            "t_full": full.summary["times"]["assemble"],
            "rel_to_full": l2_error(eb, coupled.u_nonlocal - full.u_nonlocal, zero) / d_nl_loc,
            "rel_full_local": d_nl_loc / l2_error(eb, full.u_local, zero)}


def x_profile(res, full, nbins: int | None = None):
    """Per x-slab of vertices: mean u_x of each model, max |u_c − u_nl|, |u_nl − u_loc|, |u_c − u_loc|."""
    mesh, b = res.mesh, res.basis
    xs = mesh.p[0]
    keys = np.round(xs, 9)
    levels = np.unique(keys)
    nd = b.nodal_dofs
    diff_c = np.linalg.norm((res.u_nonlocal - full.u_nonlocal)[nd], axis=0)
    diff_l = np.linalg.norm((full.u_nonlocal - full.u_local)[nd], axis=0)
    diff_cl = np.linalg.norm((res.u_nonlocal - full.u_local)[nd], axis=0)
    out = []
    for x in levels:
        m = keys == x
        out.append((x, res.u_nonlocal[nd[0, m]].mean(), full.u_nonlocal[nd[0, m]].mean(),
                    full.u_local[nd[0, m]].mean(), diff_c[m].max(), diff_l[m].max(),
                    diff_cl[m].max()))
    return np.array(out)


def make_figure(out: dict, path) -> Path:
    """Region (shaded) and, across it, the coupled − nonlocal and nonlocal − local differences."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res, full = out["coupled"], out["full"]
    prof = x_profile(res, full)
    mesh = res.mesh
    c = mesh.p[0, mesh.t].mean(axis=0)
    inreg = c[res.nonlocal_region]
    lo, hi = inreg.min(), inreg.max()
    fig, axes = plt.subplots(2, 1, figsize=(7, 5.2), sharex=True, constrained_layout=True)
    for ax in axes:
        ax.axvspan(lo, hi, color="tab:orange", alpha=0.15, lw=0)
        ax.axvline(2.0, color="k", lw=0.8, ls=":")
    axes[0].plot(prof[:, 0], prof[:, 1], "-", label="coupled")
    axes[0].plot(prof[:, 0], prof[:, 2], "--", label="fully nonlocal")
    axes[0].plot(prof[:, 0], prof[:, 3], ":", label="local FE")
    axes[0].set_ylabel("mean u_x over the cross-section")
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"nonlocal region (shaded): shell |x − 2| < 2δ, δ = {res.delta:.4f}; "
                      f"{out['share']:.0%} of the elements", fontsize=9)
    axes[1].semilogy(prof[:, 0], np.maximum(prof[:, 4], 1e-16), "o-", ms=3,
                     label="|u_coupled − u_nonlocal|")
    axes[1].semilogy(prof[:, 0], np.maximum(prof[:, 5], 1e-16), "s--", ms=3,
                     label="|u_nonlocal − u_local|")
    axes[1].semilogy(prof[:, 0], np.maximum(prof[:, 6], 1e-16), "^:", ms=3,
                     label="|u_coupled − u_local|")
    pos = prof[:, 4:7][prof[:, 4:7] > 1e-14]
    axes[1].set_ylim(0.3 * pos.min(), 3 * pos.max())
    axes[1].set_ylabel("max nodal difference\n(free dofs of each x-slab)")
    axes[1].set_xlabel("x")
    axes[1].legend(fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(n: int = 4, figure=None, verbose: bool = True) -> dict:
    """Solve both runs (and draw); returns the key numbers."""
    out = solve_both(n)
    if figure:
        out["figure"] = str(make_figure(out, figure))
    if verbose:
        res = out["coupled"]
        print(f"coupled bar: {res.mesh.t.shape[1]} tetrahedra, h = {res.h:.4f}, "
              f"delta = {res.delta:.4f}")
        print(f"  nonlocal region: {out['share']:.1%} of the elements; nonlocal work on "
              f"{out['assembled_share']:.1%} of them")
        print(f"  assembly {out['t_coupled']:.2f} s coupled vs {out['t_full']:.2f} s fully nonlocal")
        print(f"  |u_nonlocal - u_local| / |u_local| = {out['rel_full_local']:.3e}")
        print(f"  |u_coupled - u_nonlocal| / |u_nonlocal - u_local| = {out['rel_to_full']:.3e}")
        if figure:
            print(f"  wrote {out['figure']}")
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=4, help="cells across the short side")
    ap.add_argument("--figure", default=None, help="write the figure (PNG) here")
    args = ap.parse_args()
    main(args.n, args.figure)
