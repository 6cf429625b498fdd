"""Curved interface: a stiff sphere inclusion (Gmsh), plain LPS and the paper's model vs local FE.

The unit cube with a sphere of radius 0.25 at its centre, ten times stiffer
than the matrix (tutorial 5's scene), compressed between clamped layers at
z = 0 and z = 1.  For each variant ("plain", "alali-gunzburger" with Γ the
facets between the two Gmsh physical volumes) prints the relative L²
difference to the scikit-fem local solution on the same mesh, nnz, times and
the solver residual.

    python benchmarks/sphere_interface.py --h 0.15 0.1
"""
from __future__ import annotations

import argparse
import copy
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "examples"))


def main(argv=None):
    from step5_sphere import RADIUS, SCENE

    from nlfem.app import meshes
    from nlfem.app.io import read_mesh
    from nlfem.app.scene import parse_scene
    from nlfem.app.study import make_basis, run
    from nlfem.norms import l2_error

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, nargs="+", default=[0.15, 0.1])
    a = ap.parse_args(argv)
    print("| h | δ | tets | variant | ‖u_δ − u_local‖/‖u_local‖ | nnz | assembly s | residual |")
    print("|---|---|---|---|---|---|---|---|")
    for h in a.h:
        folder = Path(tempfile.mkdtemp(prefix="nlfem-sphere-"))
        msh = folder / "inclusion.msh"
        meshes.sphere_inclusion(h=h, radius=RADIUS, msh_file=msh)
        mesh = read_mesh(msh)
        for variant in ("plain", "alali-gunzburger"):
            sc = copy.deepcopy(SCENE)
            sc["model"] = {"variant": variant}
            scene = parse_scene(sc, base_dir=folder)
            res = run(scene, progress=False, write=False, mesh=mesh)
            eb = make_basis(res.mesh, "P1", intorder=4)
            zero = lambda x: np.zeros_like(x)  # noqa: E731
            rel = l2_error(eb, res.u_nonlocal - res.u_local, zero) / l2_error(eb, res.u_local, zero)
            s = res.summary
            print(f"| {res.h:.4f} | {res.delta:.4f} | {res.mesh.t.shape[1]} | {variant} | {rel:.4e} | "
                  f"{s['nnz']:,} | {s['times']['assemble']:.1f} | "
                  f"{s['solver']['nonlocal']['residual']:.1e} |", flush=True)


if __name__ == "__main__":
    main()
