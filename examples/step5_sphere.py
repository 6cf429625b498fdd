"""Tutorial step 5: a stiff spherical inclusion meshed by Gmsh.

The unit cube with a sphere of radius 0.25 at its centre (ten times stiffer
than the matrix) is meshed by :func:`nlfem.app.meshes.sphere_inclusion` (Gmsh,
physical volumes "matrix" and "inclusion"), written to a ``.msh`` file and
read back with :func:`nlfem.app.io.read_mesh` — the route any Gmsh model takes.
It is compressed between two clamped layers at z = 0 and z = 1 (lateral
faces free) and solved with plain LPS and with local FE.  With
``--figure PATH`` the script draws the displacement magnitude on the slice
y = 0.5, nonlocal beside local (the figure in the docs).

Run ``python examples/step5_sphere.py --h 0.1 --figure docs/img/sphere_slice.png``.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from nlfem.app import meshes
from nlfem.app.io import read_mesh
from nlfem.app.scene import parse_scene
from nlfem.app.study import make_basis, run
from nlfem.norms import l2_error

RADIUS = 0.25

SCENE = {
    "title": "sphere inclusion",
    "mesh": {"file": "inclusion.msh"},
    "materials": {"matrix": {"E": 1.0, "nu": 0.3}, "inclusion": {"E": 10.0, "nu": 0.3}},
    "horizon": {"delta_over_h": 1.5},
    "constraints": {"layer": 1.0, "where": ["zmin", "zmax"],
                    "value": {"zmin": [0.0, 0.0, 0.0], "zmax": [0.0, 0.0, -0.02]}},
}


def solve_inclusion(h: float = 0.15, folder=None) -> dict:
    """Mesh with Gmsh (``h``), read the .msh back, solve; return the run and key numbers."""
    folder = Path(folder or tempfile.mkdtemp(prefix="nlfem-step5-"))
    msh = folder / "inclusion.msh"
    meshes.sphere_inclusion(h=h, radius=RADIUS, msh_file=msh)
    mesh = read_mesh(msh)
    scene = parse_scene(SCENE, base_dir=folder)
    res = run(scene, progress=False, write=False, mesh=mesh)
    eb = make_basis(res.mesh, "P1", intorder=4)
    zero = lambda x: np.zeros_like(x)  # noqa: E731
    norm = l2_error(eb, res.u_local, zero)
    vol = meshes.element_volumes(res.mesh)
    return {"result": res, "h": res.h, "delta": res.delta, "nelems": res.mesh.t.shape[1],
            "nnz": res.summary["nnz"],
            "inclusion_volume": float(vol[res.mesh.subdomains["inclusion"]].sum()),
            "gamma_delta_elements": int(res.gamma_delta.sum()),
            "rel_diff": l2_error(eb, res.u_nonlocal - res.u_local, zero) / norm,
            "t_assemble": res.summary["times"]["assemble"]}


def plane_slice(mesh, values, axis: int = 1, level: float = 0.5):
    """The exact P1 restriction of vertex ``values`` to the plane ``x[axis] = level``.

    Every tetrahedron cut by the plane contributes its section (a triangle or
    a quadrilateral, split in two); returns ``(points2d, triangles, vals)`` for
    :class:`matplotlib.tri.Triangulation`.
    """
    d = mesh.p[axis] - level
    d = np.where(np.abs(d) < 1e-12, 1e-12, d)          # no vertex exactly on the plane
    edges = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
    other = [k for k in range(3) if k != axis]
    pts, vals, tris = [], [], []
    npts = 0
    t = mesh.t
    cut = (d[t].min(axis=0) < 0) & (d[t].max(axis=0) > 0)
    for e in np.nonzero(cut)[0]:
        poly, pv = [], []
        for a, b in edges:
            ia, ib = t[a, e], t[b, e]
            if d[ia] * d[ib] < 0:
                s = d[ia] / (d[ia] - d[ib])
                poly.append(mesh.p[other, ia] + s * (mesh.p[other, ib] - mesh.p[other, ia]))
                pv.append(values[ia] + s * (values[ib] - values[ia]))
        poly = np.array(poly)
        c = poly.mean(axis=0)
        order = np.argsort(np.arctan2(poly[:, 1] - c[1], poly[:, 0] - c[0]))
        poly, pv = poly[order], np.asarray(pv)[order]
        pts.append(poly)
        vals.append(pv)
        for k in range(1, len(poly) - 1):
            tris.append((npts, npts + k, npts + k + 1))
        npts += len(poly)
    return np.vstack(pts), np.array(tris), np.concatenate(vals)


def make_figure(res, path) -> Path:
    """Draw |u| on the slice y = 0.5: nonlocal, local and their difference."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import matplotlib.tri as mtri

    mags = [np.linalg.norm(u[res.basis.nodal_dofs], axis=0)
            for u in (res.u_nonlocal, res.u_local)]
    pts, tris, _ = plane_slice(res.mesh, mags[0])
    tri = mtri.Triangulation(pts[:, 0], pts[:, 1], tris)
    nl, loc = (plane_slice(res.mesh, m)[2] for m in mags)
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.6), constrained_layout=True)
    vmax = max(nl.max(), loc.max())
    panels = ((nl, f"nonlocal (LPS, δ = {res.delta:.3f})", "viridis", (0, vmax)),
              (loc, "local (P1 FE)", "viridis", (0, vmax)),
              (nl - loc, "nonlocal − local", "RdBu_r", None))
    for ax, (val, title, cmap, lim) in zip(axes, panels):
        if lim is None:
            m = np.abs(val).max() or 1.0
            lim = (-m, m)
        cs = ax.tricontourf(tri, val, levels=np.linspace(*lim, 21), cmap=cmap, extend="both")
        ax.add_patch(plt.Circle((0.5, 0.5), RADIUS, fill=False, color="w", lw=1.2, ls="--"))
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("x")
        ax.set_aspect("equal")
        fig.colorbar(cs, ax=ax, shrink=0.85, format="%.3f" if cmap == "viridis" else "%.0e")
    axes[0].set_ylabel("z")
    fig.suptitle("displacement magnitude |u| on the slice y = 0.5 (stiff sphere, "
                 "compressed along z)", fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(h: float = 0.15, figure=None, verbose: bool = True) -> dict:
    """Solve (and draw); returns the key numbers."""
    out = solve_inclusion(h)
    if figure:
        out["figure"] = str(make_figure(out["result"], figure))
    if verbose:
        print(f"sphere inclusion: {out['nelems']} tetrahedra, h = {out['h']:.4f}, "
              f"delta = {out['delta']:.4f}, nnz(K) = {out['nnz']}")
        print(f"  inclusion volume {out['inclusion_volume']:.5f} "
              f"(exact {4 / 3 * np.pi * RADIUS ** 3:.5f}); "
              f"{out['gamma_delta_elements']} elements in Gamma_delta")
        print(f"  |u_nonlocal - u_local| / |u_local| = {out['rel_diff']:.3e}; "
              f"assembly {out['t_assemble']:.2f} s")
        if figure:
            print(f"  wrote {out['figure']}")
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, default=0.1, help="Gmsh element size")
    ap.add_argument("--figure", default=None, help="write the slice figure (PNG) here")
    args = ap.parse_args()
    main(args.h, args.figure)
