"""Local–nonlocal coupling (issue 10): patch test, convergence, speed against error, solvability.

Sections (each writes a table; ``--write`` puts them in docs/coupling.md and the
figures in docs/img/):

1. patch test: affine u on a structured mesh for a ball, a slab and a region with
   corners (P1, P2); cubic u with b = −N u on a jittered mesh, error profile across
   the coupling surface (figure ``coupling_profile.png``);
2. convergence: smooth heterogeneous λ(x), μ(x), δ = 2h, coupled vs fully nonlocal vs local;
3. speed against error: the Gmsh sphere inclusion of tutorial 5, shells r ∈ {2δ, 4δ};
4. solvability: ν up to 0.45, contrast 100, direct and GMRES (iterations).

    python benchmarks/coupling_study.py [--sections 1 2 3 4] [--h 0.1] [--size 1 2] [--write]
"""
from __future__ import annotations

import argparse
import copy
import os
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..")
sys.path.insert(0, os.path.join(ROOT, "tests"))
sys.path.insert(0, os.path.join(ROOT, "examples"))
sys.path.insert(0, HERE)

import nlfem  # noqa: E402
import timing  # noqa: E402  (benchmarks/timing.py)
import nlfem.coupling as C  # noqa: E402
from nlfem.fe import interpolate, local_stiffness
from nlfem.loads import body_force, layer_dofs
from nlfem.manufactured import cubic_field  # noqa: E402
from nlfem.norms import l2_error
from nlfem.solve import solve

G = np.array([[0.3, -0.2, 0.5], [0.1, 0.4, -0.3], [0.2, 0.6, -0.1]])


def affine(x):
    return np.einsum("ij,j...->i...", G, x) + np.array([0.1, 0.2, -0.3]).reshape(
        (3,) + (1,) * (x.ndim - 1))


def padded(n, ratio, degree=1, jitter=0.0):
    from core_helpers import box_mesh, vector_basis

    h = 1.0 / n
    delta = ratio * h
    mesh = box_mesh(n, int(np.ceil(2 * delta / h - 1e-9)), jitter=jitter)
    basis = vector_basis(mesh, degree)
    return mesh, basis, delta, layer_dofs(basis, 2 * delta)


def timed_parts(basis, model, region):
    """Coupled matrix from its parts, with the nonlocal and local assembly times.

    Timed by the rule of ``benchmarks/timing.py``: the partial nonlocal assembly (plan
    included) the best of 2 calls, the local one warm (fastest of 3 after one discarded).
    """
    from nlfem.core.assembly import lps_matrix

    def partial():          # what nlfem.assemble(region=) does: the rows N of the outer elements
        pl = C.plan(basis, model, region)
        return pl, lps_matrix(basis, model, nlfem.Quadrature(), pl.outer_elements,
                              rows=pl.nonlocal_rows)

    tn = timing.best_of(partial)
    (pl, K_nl), t_nl = tn.value, tn.wall
    del tn
    tl = timing.warm_local(basis, model.lam, model.mu,
                           assemble=lambda b: local_stiffness(b, model.lam, model.mu))
    K = C.splice(K_nl, tl.value, C.row_mask(basis, pl.nonlocal_rows))
    return K, pl, t_nl, tl.wall


# ---------------------------------------------------------------------- 1. patch test
REGIONS = {"ball, radius 0.2": lambda x: ((x - 0.5) ** 2).sum(axis=0) < 0.2 ** 2,
           "slab 0.4 < x₀ < 0.6": lambda x: np.abs(x[0] - 0.5) < 0.1,
           "corner box [½, 1.2]³": C.box_region([0.5, 0.5, 0.5], [1.2, 1.2, 1.2])}


def patch_rows():
    yield ("| region | element | mesh | nonlocal elements | assembled elements | "
           "max nodal error / max nodal value of I u |\n|---|---|---|---|---|---|")
    for degree, n in ((1, 6), (2, 3)):
        mesh, basis, delta, D = padded(n, 1.0, degree)
        model = nlfem.LPS(delta, 1.5, 1.0)
        x = interpolate(basis, affine)
        for name, R in REGIONS.items():
            K, pl, _, _ = timed_parts(basis, model, R)
            u, _ = solve(K, np.zeros(basis.N), D, x, symmetric=False)
            err = np.abs(u - x).max() / np.abs(x).max()
            yield (f"| {name} | P{degree} | {n} cells + layer, δ = h | {pl.share:.1%} | "
                   f"{pl.outer_share:.1%} | {err:.1e} |")


def profile(n=10, write_fig=None):
    """Cubic u, jittered mesh, slab region: nodal error binned by distance to the coupling surface."""
    mesh, basis, delta, D = padded(n, 1.0, jitter=0.2)
    model = nlfem.LPS(delta, 1.5, 1.0)
    u = cubic_field(1)
    F = body_force(basis, lambda x: -u.navier(1.5, 1.0)(x))
    x = interpolate(basis, u)
    half = 0.15
    slab = lambda p: np.abs(p[0] - 0.5) < half  # noqa: E731
    Kc, pl, _, _ = timed_parts(basis, model, slab)
    sols = {"coupled": solve(Kc, F, D, x, symmetric=False)[0],
            "nonlocal": solve(nlfem.assemble(basis, model), F, D, x)[0],
            "local": solve(local_stiffness(basis, 1.5, 1.0), F, D, x)[0]}
    free = np.setdiff1d(np.arange(basis.N), D)
    s = np.abs(basis.doflocs[0] - 0.5) - half
    h = 1.0 / n
    edges = np.arange(-half, 0.5 - 2 * delta + 1e-9, h / 2)
    prof = []
    for lo in edges:
        m = np.intersect1d(free, np.flatnonzero((s >= lo) & (s < lo + h / 2)))
        if m.size:
            prof.append((lo + h / 4, m.size, *(np.abs(v - x)[m].max() for v in sols.values())))
    from core_helpers import body_elements
    body = body_elements(mesh)
    l2 = {k: l2_error(basis, v, u, body) for k, v in sols.items()}
    if write_fig:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        p = np.array(prof)
        fig, ax = plt.subplots(figsize=(6.4, 3.6), constrained_layout=True)
        for j, (k, st) in enumerate(zip(sols, ("o-", "s--", "^:"))):
            ax.plot(p[:, 0], p[:, 2 + j], st, label=k, ms=4)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.text(0.002, ax.get_ylim()[1] * 0.95, "coupling surface", fontsize=8, va="top")
        ax.set_xlabel("signed distance to the coupling surface (< 0: nonlocal region)")
        ax.set_ylabel("max nodal error |u_h − u|")
        ax.set_title(f"cubic u, b = −N u, jittered mesh, δ = h = {h:.3f}", fontsize=10)
        ax.legend()
        Path(write_fig).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(write_fig, dpi=110)
        plt.close(fig)
    return prof, l2, delta


def profile_rows(write_fig=None):
    prof, l2, delta = profile(write_fig=write_fig)
    yield ("| distance to coupling surface | free dofs | coupled | fully nonlocal | local FE |\n"
           "|---|---|---|---|---|")
    for d, m, c, nl, lo in prof:
        yield f"| {d:+.4f} | {m} | {c:.2e} | {nl:.2e} | {lo:.2e} |"
    yield ""
    yield (f"L² error on the body: coupled {l2['coupled']:.4e}, fully nonlocal "
           f"{l2['nonlocal']:.4e}, local FE {l2['local']:.4e}.")


# ---------------------------------------------------------------------- 2. convergence
def mu_fun(x):
    return 1.0 + 0.3 * x[0] * x[1] + 0.2 * x[2] ** 2


def convergence_rows(ns=(4, 6)):
    from core_helpers import body_elements
    from nlfem.pointwise.elasticity import navier

    u = cubic_field(1)
    yield ("| body cells | h | δ | elements | assembled share | coupled L² | rate | fully "
           "nonlocal L² | rate | local FE L² | rate | coupled − nonlocal |\n"
           "|---|---|---|---|---|---|---|---|---|---|---|---|")
    prev = None
    for n in ns:
        mesh, basis, delta, D = padded(n, 2.0, jitter=0.2)
        model = nlfem.LPS(delta, mu_fun, mu_fun)          # λ = μ: no dilatation form
        F = body_force(basis, lambda x: -navier(u, x.reshape(3, -1), mu_fun, mu_fun,
                                                h=1e-3).reshape(x.shape))
        x = interpolate(basis, u)
        region = lambda p: p[0] < 0.4  # noqa: E731 - half of the body nonlocal
        # one assembly: the region's rows of the full matrix are the rows the coupled
        # assembly computes (equal to 1e-14, tests/test_coupling.py)
        K = nlfem.assemble(basis, model)
        KL = local_stiffness(basis, mu_fun, mu_fun)
        pl = C.plan(basis, model, region)
        Kc = C.splice(K, KL, C.row_mask(basis, pl.nonlocal_rows))
        uc, _ = solve(Kc, F, D, x, symmetric=False)
        un, _ = solve(K, F, D, x)
        ul, _ = solve(KL, F, D, x)
        body = body_elements(mesh)
        e = [l2_error(basis, v, u, body) for v in (uc, un, ul)]
        dcn = l2_error(basis, uc - un, lambda p: np.zeros_like(p), body)
        r = ["", "", ""] if prev is None else [f"{np.log(a / b) / np.log(n / prev[0]):.2f}"
                                              for a, b in zip(prev[1], e)]
        prev = (n, e)
        yield (f"| {n} | {1 / n:.4f} | {delta:.4f} | {mesh.t.shape[1]} | {pl.outer_share:.1%} | "
               f"{e[0]:.4e} | {r[0]} | {e[1]:.4e} | {r[1]} | {e[2]:.4e} | {r[2]} | {dcn:.2e} |")


# ---------------------------------------------------------------------- 3. sphere
SPHERE_RESULTS: list = []


def sphere_findings() -> str:
    """A paragraph with the measured speed-ups and errors of :func:`sphere_rows`."""
    out = ["", "**Findings (computed from the table above).**"]
    for r in SPHERE_RESULTS:
        out.append(f"Box {r['size']:g}, {r['model']}: {r['share']:.0%} of the elements nonlocal, "
                   f"{r['assembled']:.0%} assembled nonlocally, nonlocal assembly "
                   f"{r['speedup']:.1f}× faster than fully nonlocal; the coupled solution differs "
                   f"from the fully nonlocal one by {r['rel']:.0%} of the fully nonlocal one's "
                   f"difference to local FE, and the region holds {r['inside']:.0%} of that "
                   "difference (squared L² norm).")
    return "\n".join(o if o.startswith("**") or not o else f"- {o}" for o in out)


def sphere_rows(hs=(0.1,), sizes=(1.0,)):
    from step5_sphere import RADIUS, SCENE

    from nlfem.app import meshes
    from nlfem.app.io import read_mesh
    from nlfem.app.scene import parse_scene
    from nlfem.app.study import (constrained_dofs, coupling_region, load_function, make_basis,
                                 material_fields, prescribed_values)
    from nlfem.core.model import LPS

    yield ("| mesh h | box | δ | tets | model | nonlocal elements | assembled elements | "
           "nonlocal assembly s | speed-up | local assembly s | peak MiB (assembly) | nnz | "
           "$\\lVert u - u_{\\mathrm{nl}}\\rVert / \\lVert u_{\\mathrm{nl}} - u_{\\mathrm{loc}}\\rVert$ | $\\lVert u - u_{\\mathrm{loc}}\\rVert / \\lVert u_{\\mathrm{loc}}\\rVert$ | share of $\\lVert u_{\\mathrm{nl}} - u_{\\mathrm{loc}}\\rVert^2$ "
           "in the region | solver |\n"
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for h, size in ((h, size) for size in sizes for h in hs):
        folder = Path(tempfile.mkdtemp(prefix="nlfem-coupling-"))
        msh = folder / "inclusion.msh"
        meshes.sphere_inclusion(h=h, radius=RADIUS, size=size, msh_file=msh)
        mesh = read_mesh(msh)
        hm = meshes.mesh_size(mesh)
        sc = copy.deepcopy(SCENE)
        scene0 = parse_scene(sc, base_dir=folder)
        delta = scene0.horizon.value(hm)
        mid, lam, mu = material_fields(scene0, mesh)
        basis = make_basis(mesh, "P1")
        groups = constrained_dofs(scene0, basis, delta)
        D = np.unique(np.concatenate(list(groups.values())))
        x = prescribed_values(scene0, basis, groups)
        f = np.zeros(basis.N)
        assert load_function(scene0) is None
        model = LPS(delta, lam, mu)
        eb = make_basis(mesh, "P1", intorder=4)
        zero = lambda p: np.zeros_like(p)  # noqa: E731
        timing.jit_warmup(1)
        tl = timing.warm_local(basis, lam, mu, assemble=lambda b: local_stiffness(b, lam, mu))
        K_loc, t_loc = tl.value, tl.wall
        del tl
        u_loc, _ = solve(K_loc, f, D, x)
        tracemalloc.start()
        tk = timing.best_of(lambda: nlfem.assemble(basis, model))
        K, t_full = tk.value, tk.wall
        del tk
        peak_full = tracemalloc.get_traced_memory()[1] / 2 ** 20
        tracemalloc.stop()
        big = size > 1
        u_nl, info = solve(K, f, D, x, method="cg" if big else "direct", basis=basis)
        dnl = l2_error(eb, u_nl - u_loc, zero)
        nloc = l2_error(eb, u_loc, zero)
        ne = mesh.t.shape[1]
        yield (f"| {hm:.4f} | {size:g} | {delta:.4f} | {ne} | fully nonlocal | 100% | 100% | "
               f"{t_full:.1f} | 1.0 | {t_loc:.2f} (local FE) | {peak_full:.0f} | {K.nnz:,} | 0 | {dnl / nloc:.4f} | "
               f"100% | {info['method']} ({info['iterations']} its) |")
        del K
        cen = mesh.p[:, mesh.t].mean(axis=1)
        lo, hi = mesh.p.min(axis=1), mesh.p.max(axis=1)
        free_faces = (np.minimum(cen[:2] - lo[:2, None], hi[:2, None] - cen[:2]).min(axis=0)
                      < 2 * delta)                     # within 2δ of the free lateral faces
        for k in (2, 4, "2+faces"):
            sc = copy.deepcopy(SCENE)
            sc["model"] = {"region": {"near_interface": f"{2 if k == '2+faces' else k}delta"}}
            scene = parse_scene(sc, base_dir=folder)
            region = coupling_region(scene, mesh, delta, D)
            if k == "2+faces":
                region = C.Region(C.element_mask(mesh, region) | free_faces, constrained=D)
            tracemalloc.start()
            Kc, pl, t_nl, t_l = timed_parts(basis, model, region)
            peak = tracemalloc.get_traced_memory()[1] / 2 ** 20
            tracemalloc.stop()
            ug, infog = solve(Kc, f, D, x, method="gmres", symmetric=False, basis=basis)
            uc = ug if big else solve(Kc, f, D, x, method="direct", symmetric=False)[0]
            inside = np.flatnonzero(pl.region_elements)
            sh = (l2_error(eb, u_nl - u_loc, zero, inside) / dnl) ** 2
            dc = l2_error(eb, uc - u_nl, zero)
            dl = l2_error(eb, uc - u_loc, zero)
            name = "shell r = 2δ ∪ free faces (2δ)" if k == "2+faces" else f"shell r = {k}δ"
            SPHERE_RESULTS.append({"size": size, "model": name, "share": pl.share,
                                   "assembled": pl.outer_share, "speedup": t_full / t_nl,
                                   "rel": dc / dnl, "inside": sh})
            yield (f"| {hm:.4f} | {size:g} | {delta:.4f} | {ne} | {name} | {pl.share:.0%} | "
                   f"{pl.outer_share:.0%} | {t_nl:.1f} | {t_full / t_nl:.1f} | {t_l:.2f} | "
                   f"{peak:.0f} | {Kc.nnz:,} | {dc / dnl:.3f} | {dl / nloc:.4f} | {sh:.0%} | "
                   f"{'' if big else 'direct; '}GMRES {infog['iterations']} its |")


# ---------------------------------------------------------------------- 4. solvability
def solvability_rows(n=8):
    from core_helpers import box_mesh, vector_basis

    mesh = box_mesh(n, jitter=0.2)
    basis = vector_basis(mesh)
    c = mesh.p[:, mesh.t].mean(axis=1)
    delta = 1.0 / n
    gamma = nlfem.Plane((1, 0, 0), (0.5, 0, 0))
    region = C.near(gamma, 2 * delta)
    D = basis.get_dofs().all()
    F = body_force(basis, lambda x: np.stack([np.ones_like(x[0]), 0.5 + 0 * x[0],
                                              -np.ones_like(x[0])]))
    yield ("| ν | contrast | direct s | GMRES iterations | GMRES s | GMRES residual | "
           "$\\lVert u_{\\mathrm{gmres}} - u_{\\mathrm{direct}}\\rVert / \\lVert u_{\\mathrm{direct}}\\rVert$ | asymmetry $\\lVert K - K^{\\mathsf T}\\rVert / \\lVert K\\rVert$ |\n"
           "|---|---|---|---|---|---|---|---|")
    for nu in (0.3, 0.45):
        for contrast in (1.0, 100.0):
            E = np.where(c[0] > 0.5, contrast, 1.0)
            lam, mu = nlfem.lame_from_young(1.0, nu)
            model = nlfem.LPS(delta, lam * E, mu * E)
            K = nlfem.assemble(basis, model, region=region)
            t0 = time.perf_counter()
            ud, _ = solve(K, F, D, method="direct", symmetric=False)
            td = time.perf_counter() - t0
            t0 = time.perf_counter()
            ug, info = solve(K, F, D, method="gmres", symmetric=False, basis=basis, tol=1e-10)
            tg = time.perf_counter() - t0
            asym = abs(K - K.T).max() / abs(K).max()
            yield (f"| {nu} | {contrast:g} | {td:.2f} | {info['iterations']} | {tg:.2f} | "
                   f"{info['residual']:.1e} | {np.linalg.norm(ug - ud) / np.linalg.norm(ud):.1e} | "
                   f"{asym:.1e} |")


INTRO = """# Local–nonlocal coupling

Produced by `python benchmarks/coupling_study.py --write` (`NLFEM_NUM_THREADS=2`; times
are wall-clock on a shared 2-core machine that other jobs were loading, so they are noisy:
the deterministic cost measure is the share of "assembled elements", to which the
nonlocal assembly time is proportional). `nlfem.assemble(basis, model, region=R)`
uses the LPS form on the rows of the dofs of the region's elements and scikit-fem's
elasticity (same λ(x), μ(x)) on all other rows — the splice construction
(`nlfem.coupling.splice`). Only the outer points within δ of those rows' supports are
assembled nonlocally ("assembled elements"); the rows are then exactly the rows of the
fully nonlocal matrix (`tests/test_coupling.py` checks it to 1e-14).

## 1. Patch test

Homogeneous medium (λ = 1.5, μ = 1), structured mesh (unit-cube body plus a 2δ layer
where u is prescribed), affine u, no load. Both models reproduce affine fields row by
row, so the spliced system does too: no ghost forces for any region shape.
"""

PROFILE = """
On a jittered mesh (interior vertices moved by 0.2 h) neither model is exact for a cubic
u with b = −N u; the error profile across the coupling surface (slab 0.35 < x₀ < 0.65,
δ = h = 1/10) shows the coupled error following the nonlocal error inside and the local
error outside, with no $O(1)$ spike at the surface:

![error across the coupling surface](img/coupling_profile.png)
"""

CONV = """
## 2. Convergence (smooth heterogeneous materials, δ = 2h)

λ(x) = μ(x) = 1 + 0.3 x₀x₁ + 0.2 x₂² (λ = μ: the LPS dilatation form vanishes, which
keeps the δ = 2h assemblies of this study affordable on a 2-core machine; heterogeneous
λ ≠ μ is covered by the exactness tests of the rows in `tests/test_coupling.py`), cubic
u, b = −N u (Navier operator of the variable-coefficient local model, by finite
differences), u prescribed on the 2δ layer, jittered meshes; region: the elements with
centroid x₀ < 0.4 (the coupling surface cuts the body in two; about half of the free rows
are local). L² error on the body against the exact u. The
coupled matrix is spliced from the full one's rows (identical to the partial assembly's
rows, see the tests), so each mesh needs one δ = 2h assembly; two meshes are all that fit
in this run's time budget.
"""

SPHERE = """
## 3. Speed against error (sphere inclusion, tutorial 5)

The Gmsh sphere inclusion of tutorial 5 (stiff ball, E = 10 inside, 1 outside, clamped
layers of width δ at z = 0 and z = 1 with a compression, lateral faces free), δ = 1.5 h.
Shells `model.region = { near_interface = "2delta" }` / `"4delta"` ($\\operatorname{dist}(x, \\Gamma) < r$)
against the fully nonlocal model. "Nonlocal assembly s" is the partial LPS assembly
(with the plan), "speed-up" its ratio to the full assembly; the last two columns are the
difference to the fully nonlocal solution relative to the fully nonlocal one's
difference to local FE, and the difference to local FE. Peak memory: tracemalloc peak
during assembly. Times follow `benchmarks/timing.py`: the nonlocal assemblies (full, and
partial with the plan) are the best of 2 calls after a JIT warm-up, the local one is warm
(one call discarded, then the fastest of 3); all rows of one mesh share one process.
"""

SPHERE_EXPLAIN = """
Why the targets (≥ 5× less nonlocal assembly time on the 0.1-mesh, solution within 10 %
of the fully nonlocal one's difference to local FE) are missed here:

* **Cost.** Exact nonlocal rows need the outer points within δ of their supports, so
  the assembled zone is the region grown by about δ + 2h (the support of the rows, the
  horizon, and the centroid bound of `outer_elements_for`). In the unit cube with a
  sphere of radius 0.25 and δ = 1.5 h ≈ 0.16, a shell of half-width 2δ already reaches
  the faces of the box, and the grown zone is the whole mesh: no saving is possible.
  In the box of side 2 the 2δ shell is a small part of the volume, yet the grown zone
  is several times larger (the "assembled elements" column); the speed-up follows that
  column (the assembly cost is proportional to the outer points assembled).
* **Error.** The region columns "share of $\\lVert u_{\\mathrm{nl}} - u_{\\mathrm{loc}}\\rVert^2$ in the region" show where the
  fully nonlocal model differs from local FE: the share grows with the region's volume
  instead of being concentrated at Γ. The plain LPS model differs from local elasticity
  everywhere near the free lateral faces (truncated horizons soften a surface layer,
  the peridynamic surface effect) and at the clamped layers, and those differences
  change the global compliance, so a displacement difference of L² type is spread over
  the whole body. A region around Γ cannot reproduce it; adding the free faces to the
  region ("∪ free faces") shows how much of the gap they account for. The coupling
  itself adds no error of its own (section 1: round-off for affine fields, no spike at
  the coupling surface for cubic ones).
"""

SOLV = """
## 4. Solvability

The spliced matrix is not symmetric. Box 8³ (jittered), δ = h, a plane interface at
x₀ = ½ with E jumping by the contrast, region = `near(Γ, 2δ)`, clamped boundary, body
force (1, ½, −1). Direct (SuperLU) against GMRES(100) preconditioned by pyamg smoothed
aggregation (non-symmetric), `nlfem.solve.solve(..., symmetric=False)`.
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sections", type=int, nargs="+", default=[1, 2, 3, 4])
    ap.add_argument("--h", type=float, nargs="+", default=[0.1])
    ap.add_argument("--size", type=float, nargs="+", default=[1.0, 2.0],
                    help="box sides of the sphere scene (the sphere keeps radius 0.25)")
    ap.add_argument("--write", action="store_true")
    a = ap.parse_args(argv)
    fig = os.path.join(ROOT, "docs", "img", "coupling_profile.png") if a.write else None
    parts = {}

    def emit(k, lines):
        for line in lines:
            print(line, flush=True)
            parts[k].append(line)

    for k in sorted(set(a.sections)):
        parts[k] = []
        if k == 1:
            parts[k].append(INTRO)
            emit(k, patch_rows())
            parts[k].append(PROFILE)
            emit(k, profile_rows(fig))
        elif k == 2:
            parts[k].append(CONV)
            emit(k, convergence_rows())
        elif k == 3:
            parts[k].append(SPHERE)
            emit(k, sphere_rows(tuple(a.h), tuple(a.size)))
            parts[k].append(sphere_findings())
            parts[k].append(SPHERE_EXPLAIN)
        elif k == 4:
            parts[k].append(SOLV)
            emit(k, solvability_rows())
    if a.write:
        path = os.path.join(ROOT, "docs", "coupling.md")
        write_sections(path, {k: "\n".join(v) for k, v in parts.items()})
        print(f"wrote {path}")


def write_sections(path, new: dict) -> None:
    """Replace sections ``new`` (number -> text) of ``path`` in place, keeping everything
    else (the other sections and the text around them); a section not yet there is appended."""
    import re

    text = open(path).read() if os.path.exists(path) else ""
    for k in sorted(new):
        block = f"<!-- section {k} -->\n{new[k]}\n<!-- end section {k} -->"
        pat = re.compile(rf"<!-- section {k} -->\n.*?\n<!-- end section {k} -->", re.S)
        if pat.search(text):
            text = pat.sub(lambda _m: block, text, count=1)
        else:
            text = text.rstrip("\n") + ("\n\n" if text else "") + block + "\n"
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, path)


if __name__ == "__main__":
    main()
