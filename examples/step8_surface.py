"""Tutorial step 8: a composite cantilever with free faces, loaded by a traction.

The scene ``examples/step8_surface.toml``: a beam 2 × 0.6 × 0.6 with a sphere of
radius 0.2 at its centre, ten times stiffer than the matrix (ν = 0.3), clamped in a
2δ layer at x = 0 and pulled down by the traction (0, 0, −0.01) on the far face
x = 2; every other face is free, δ = 1.5 h.  It is solved with plain LPS, with the
corrected interface model alone (step 6) and with the corrected interface plus the
surface-corrected model at the free faces (``[model] surface = "corrected"``), each
next to local P1 FE on the same mesh: relative L² difference in the whole beam and
in the band |d| < 2δ around the sphere, the tip deflection (mean u_z on x = 2), and
the resultant of the traction load.

Run ``python examples/step8_surface.py --h 0.2 0.15 0.12`` (``--write`` puts the
table into ``docs/tutorials/step8_surface.md``).
"""
from __future__ import annotations

import argparse
import copy
from pathlib import Path

import numpy as np

from nlfem.app import meshes
from nlfem.app.scene import parse_scene, read_scene_dict
from nlfem.app.study import make_basis, run
from nlfem.interface.geometry import FacetInterface
from nlfem.norms import l2_error

HERE = Path(__file__).resolve().parent
SCENE = read_scene_dict(HERE / "step8_surface.toml")
DOC = HERE.parent / "docs" / "tutorials" / "step8_surface.md"
START, END = "<!-- step8:start -->", "<!-- step8:end -->"

#: the models compared: name → the scene's [model] table
MODELS = {"plain": {"variant": "plain", "surface": "none"},
          "corrected interface": {"variant": "corrected", "surface": "none"},
          "corrected": {"variant": "corrected", "surface": "corrected"}}


def beam_mesh(h: float):
    """The scene's mesh at element size ``h`` (Gmsh, via the scene's generator parameters)."""
    m = SCENE["mesh"]
    return meshes.sphere_inclusion(h=h, size=m["size"], radius=m["radius"], center=m["center"],
                                   names=tuple(m["names"]))


def compare(h: float, models=tuple(MODELS)) -> list:
    """Mesh the beam at ``h`` once and run the scene with each model; one row per model."""
    mesh = beam_mesh(h)
    gamma = FacetInterface(mesh)
    dcen = np.asarray(gamma.signed_distance(mesh.p[:, mesh.t].mean(axis=1)))
    zero = lambda x: np.zeros_like(x)  # noqa: E731
    length = SCENE["mesh"]["size"][0]
    rows = []
    for name in models:
        scene = copy.deepcopy(SCENE)
        scene["mesh"]["h"] = h
        scene["model"] = dict(MODELS[name])              # the only table that changes
        res = run(parse_scene(scene, base_dir=HERE), progress=False, write=False, mesh=mesh)
        eb = make_basis(res.mesh, "P1", intorder=4)
        band = np.flatnonzero(np.abs(dcen) < 2 * res.delta)
        diff = res.u_nonlocal - res.u_local
        X = res.basis.doflocs
        tip = np.flatnonzero((np.arange(res.basis.N) % 3 == 2) & (np.abs(X[0] - length) < 1e-9))
        load = res.summary["loads"][0]
        rows.append({"h": res.h, "delta": res.delta, "tets": int(res.mesh.t.shape[1]),
                     "dofs": int(res.basis.N), "model": name,
                     "rel_diff": l2_error(eb, diff, zero) / l2_error(eb, res.u_local, zero),
                     "rel_diff_band": (l2_error(eb, diff, zero, elements=band)
                                       / l2_error(eb, res.u_local, zero, elements=band)),
                     "tip": float(res.u_nonlocal[tip].mean()),
                     "tip_local": float(res.u_local[tip].mean()),
                     "force": load["force"], "area": load["area"], "traction": load["value"],
                     "residual": res.summary["solver"]["nonlocal"]["residual"]})
    return rows


def table(rows) -> str:
    """The results as a Markdown table (one line per mesh and model, local FE first)."""
    out = ["| h | δ | tets | model | ‖u − u_loc‖/‖u_loc‖ | in the band \\|d\\| < 2δ | "
           "tip u_z | tip / local |", "|---|---|---|---|---|---|---|---|"]
    for h in dict.fromkeys(r["h"] for r in rows):
        rs = [r for r in rows if r["h"] == h]
        r0 = rs[0]
        out.append(f"| {h:.4f} | {r0['delta']:.4f} | {r0['tets']} | local P1 | 0 | 0 | "
                   f"{r0['tip_local']:.4e} | 1 |")
        for r in rs:
            out.append(f"| {h:.4f} | {r['delta']:.4f} | {r['tets']} | {r['model']} | "
                       f"{r['rel_diff']:.3e} | {r['rel_diff_band']:.3e} | {r['tip']:.4e} | "
                       f"{r['tip'] / r['tip_local']:.3f} |")
    r0 = rows[0]
    force = ", ".join(f"{f:.3e}" for f in r0["force"])
    applied = ", ".join(f"{t * r0['area']:.3e}" for t in r0["traction"])
    out += ["", f"Traction load: area {r0['area']:.4f}, resultant ({force}) = traction × area "
            f"({applied})."]
    return "\n".join(out)


def write_doc(text: str) -> None:
    """Replace the block between the markers of ``docs/tutorials/step8_surface.md``."""
    doc = DOC.read_text()
    a, b = doc.index(START), doc.index(END)
    head = f"{START}\n<!-- generated by examples/step8_surface.py --write; do not edit -->\n"
    DOC.write_text(doc[:a] + head + text + "\n" + doc[b:])


def main(hs=(0.2, 0.15), models=tuple(MODELS), write=False, verbose=True) -> dict:
    rows = [r for h in hs for r in compare(h, models)]
    text = table(rows)
    if verbose:
        print(text)
    if write:
        write_doc(text)
    return {"rows": rows, "table": text}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--h", type=float, nargs="+", default=[0.2, 0.15])
    ap.add_argument("--write", action="store_true", help="update docs/tutorials/step8_surface.md")
    a = ap.parse_args()
    main(a.h, write=a.write)
