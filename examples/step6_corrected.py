"""Tutorial step 6: plain LPS, the paper's interface model and the corrected model, side by side.

The sphere inclusion of step 5 (unit cube, sphere of radius 0.25 ten times
stiffer, compressed between clamped layers at z = 0 and z = 1) is solved with
``model.variant = "plain"``, ``"alali-gunzburger"`` and ``"corrected"`` for a few
mesh sizes (δ = 1.5 h).  For each the relative L² difference to the local P1
solution on the same mesh is printed, in the whole body and in the band
|d| < 2δ; ``--figure PATH`` plots it against δ.

Run ``python examples/step6_corrected.py --h 0.2 0.15 0.1 --figure docs/img/corrected_vs_delta.png``.
"""
from __future__ import annotations

import argparse
import copy
import sys
import tempfile
from pathlib import Path

import numpy as np

from nlfem.app import meshes
from nlfem.app.io import read_mesh
from nlfem.app.scene import parse_scene
from nlfem.app.study import make_basis, run
from nlfem.interface.geometry import FacetInterface
from nlfem.norms import l2_error

sys.path.insert(0, str(Path(__file__).resolve().parent))
from step5_sphere import RADIUS, SCENE  # noqa: E402  (step 5's scene and radius)

VARIANTS = ("plain", "alali-gunzburger", "corrected")


def compare(h: float, folder=None) -> list:
    """Mesh the inclusion at ``h`` and solve with the three variants; one row per variant."""
    folder = Path(folder or tempfile.mkdtemp(prefix="nlfem-step6-"))
    msh = folder / "inclusion.msh"
    meshes.sphere_inclusion(h=h, radius=RADIUS, msh_file=msh)
    mesh = read_mesh(msh)
    gamma = FacetInterface(mesh)
    dcen = np.asarray(gamma.signed_distance(mesh.p[:, mesh.t].mean(axis=1)))
    zero = lambda x: np.zeros_like(x)  # noqa: E731
    rows = []
    for variant in VARIANTS:
        scene = copy.deepcopy(SCENE)
        scene["model"] = {"variant": variant}          # the only line that changes
        res = run(parse_scene(scene, base_dir=folder), progress=False, write=False, mesh=mesh)
        eb = make_basis(res.mesh, "P1", intorder=4)
        band = np.flatnonzero(np.abs(dcen) < 2 * res.delta)
        diff = res.u_nonlocal - res.u_local
        rows.append({"h": res.h, "delta": res.delta, "variant": variant,
                     "rel_diff": l2_error(eb, diff, zero) / l2_error(eb, res.u_local, zero),
                     "rel_diff_band": (l2_error(eb, diff, zero, elements=band)
                                       / l2_error(eb, res.u_local, zero, elements=band)),
                     "residual": res.summary["solver"]["nonlocal"]["residual"]})
    return rows


#: line style per variant of the figures (others: dotted gray)
STYLES = {"plain": ("o-", "C0"), "alali-gunzburger": ("o-", "C1"), "corrected": ("o-", "C2"),
          "local FE": ("s--", "gray")}


def figure(rows, path, panels=(("rel_diff", "whole body"), ("rel_diff_band", "band |d| < 2δ")),
           ylabel="‖u_δ − u_local‖ / ‖u_local‖"):
    """One log-log panel per ``(key, title)`` of ``panels``: ``row[key]`` against δ, a line per variant."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 3.6))
    names = list(dict.fromkeys(r["variant"] for r in rows))
    for ax, (key, title) in zip(axs, panels):
        for v in names:
            rs = sorted([r for r in rows if r["variant"] == v], key=lambda r: r["delta"])
            fmt, col = STYLES.get(v, (":", "gray"))
            ax.loglog([r["delta"] for r in rs], [r[key] for r in rs], fmt, color=col, label=v)
        ax.set_xlabel("δ (= 1.5 h)")
        ax.set_ylabel(ylabel)
        ax.set_title(title, fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    axs[0].legend(fontsize=8)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(hs=(0.2, 0.15), fig=None, verbose=True) -> dict:
    rows = [r for h in hs for r in compare(h)]
    if verbose:
        print("| h | δ | variant | whole body | band |d| < 2δ | residual |")
        print("|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['h']:.4f} | {r['delta']:.4f} | {r['variant']} | {r['rel_diff']:.3e} | "
                  f"{r['rel_diff_band']:.3e} | {r['residual']:.1e} |")
    if fig:
        figure(rows, fig)
    return {"rows": rows}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, nargs="+", default=[0.2, 0.15])
    ap.add_argument("--figure", default=None)
    a = ap.parse_args()
    main(a.h, a.figure)
