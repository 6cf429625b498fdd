"""Solving at scale (issue 8 §4): direct against AMG-CG against matrix-free, measured.

On the unit cube meshed with ``MeshTet.init_tensor`` at N cells per side, δ = 2h,
λ = 1.5, μ = 1, cubic manufactured solution (b = −N u), for each N in a fresh
subprocess (its peak resident memory is reported), two sets of prescribed dofs:

* ``layer``: u prescribed on every dof reaching into the 2δ layer (the issue's
  configuration; few free dofs on small meshes);
* ``face``: u prescribed on the face x = 0 only (free surfaces elsewhere; many
  free dofs, the hard case for the solvers), for N ≤ ``--face-max`` (16).

Measured: assembly of K, of the matrix-free factors (``K(μ, μ)`` and the θ map) and
of scikit-fem's local elasticity; nnz and bytes of the condensed K against the
restricted factors; one matvec of each; and the solves — SuperLU (``direct``),
AMG-CG with the local-elasticity preconditioner (``cg/local``) and with the
nonlocal shear preconditioner (``cg/shear``), the matrix-free operator with CG
(``mf/shear``, ``mf/local``) and what ``method="auto"`` chose.  The cost model of
:func:`nlfem.solve.solve` (``COST_MODEL``) is refitted from the direct and CG runs
and the issue's 32³ case is extrapolated from it (stated as an extrapolation).

Usage::

    python benchmarks/bench_solve.py                 # N = 12, 16, 20 (about 15 minutes)
    python benchmarks/bench_solve.py --sizes 12 16   # the docs table sizes only
    python benchmarks/bench_solve.py --write         # also write docs/solvers.md
    python benchmarks/bench_solve.py --render        # rewrite docs/solvers.md from the JSON
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import timing  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
JSON = ROOT / "benchmarks" / "bench_solve.json"
DOC = ROOT / "docs" / "solvers.md"
LAM, MU = 1.5, 1.0
#: a direct solve predicted above these is skipped (this machine: 2 cores, 24 GiB, shared)
DIRECT_MAX_BYTES = 1.5 * 2 ** 30
DIRECT_MAX_SECONDS = 240.0


def mesh(N):
    import skfem
    g = np.linspace(0, 1, N + 1)
    return skfem.MeshTet.init_tensor(g, g, g)


def csr_bytes(A):
    return int(A.data.nbytes + A.indices.nbytes + A.indptr.nbytes)


def best_time(fn, *args, repeat=5):
    """Least CPU seconds of ``repeat`` calls ``fn(*args)``."""
    best = np.inf
    for _ in range(repeat):
        t = time.process_time()
        fn(*args)
        best = min(best, time.process_time() - t)
    return best


def timed(fn, *args, **kw):
    """``(result, wall seconds, CPU seconds of this process)``."""
    w, c = time.perf_counter(), time.process_time()
    out = fn(*args, **kw)
    return out, time.perf_counter() - w, time.process_time() - c


def single(N, face_max=16, colamd_at=12):
    """All measurements for one N in this process (called in a subprocess).

    The ``face`` configuration (many free dofs) only up to ``face_max`` cells per side:
    beyond, four CG runs on it would not fit the ~3 GiB a process may take here.
    """
    import scipy.sparse.linalg as spla
    import skfem
    import nlfem
    from nlfem.fe import interpolate, local_stiffness
    from nlfem.loads import body_force, layer_dofs
    from nlfem.manufactured import cubic_field
    from nlfem.matrix_free import matrix_free_operator
    from nlfem.solve import solve
    from nlfem.solvers import factorization_estimate

    h = 1.0 / N
    delta = 2 * h
    model = nlfem.LPS(delta, LAM, MU)
    small = skfem.Basis(mesh(3), skfem.ElementVector(skfem.ElementTetP1()))
    matrix_free_operator(small, nlfem.LPS(0.3, LAM, MU))         # JIT warm-up
    timing.jit_warmup(1)
    basis = skfem.Basis(mesh(N), skfem.ElementVector(skfem.ElementTetP1()))
    out = {"N": N, "ndofs": int(basis.N), "delta_over_h": 2, "load_start": os.getloadavg()[0],
           "timing": timing.caption(1)}
    # benchmarks/timing.py: local warm (min of 3 after one discarded), nonlocal best of 2
    tl = timing.warm_local(basis, LAM, MU, assemble=lambda b: local_stiffness(b, LAM, MU))
    out["t_local"], out["cpu_local"] = tl.wall, tl.cpu
    tk = timing.best_of(lambda: nlfem.assemble(basis, model))
    K, out["t_assemble"], out["cpu_assemble"] = tk.value, tk.wall, tk.cpu
    out.update(nnz_K=int(K.nnz), bytes_K=csr_bytes(K))
    tf = timing.best_of(lambda: matrix_free_operator(basis, model))
    op, out["t_factors"], out["cpu_factors"] = tf.value, tf.wall, tf.cpu
    del tl, tk, tf
    out.update(nnz_Ks=int(op.Ks.nnz), nnz_D=int(op.D.nnz), bytes_factors=op.nbytes)
    u = cubic_field(1)
    Nu = u.navier(LAM, MU)
    f = body_force(basis, lambda X: -Nu(X))
    x = interpolate(basis, u)
    rng = np.random.default_rng(0)
    out["configs"] = {}
    for name in ("layer", "face") if N <= face_max else ("layer",):
        try:
            D = (layer_dofs(basis, 2 * delta) if name == "layer"
                 else basis.get_dofs(lambda X: X[0] < 1e-12).all())
        except ValueError:            # the layer covers the whole mesh
            continue
        free = np.setdiff1d(np.arange(basis.N), D)
        if free.size == 0:
            continue
        A = K[free][:, free].tocsr()
        opF = op.restrict(free)
        v = rng.standard_normal(free.size)
        c = {"free": int(free.size), "nnz_A": int(A.nnz), "bytes_A": csr_bytes(A),
             "nnz_factors": opF.nnz, "bytes_factors": opF.nbytes,
             "matvec_A": best_time(A.dot, v), "matvec_mf": best_time(opF.matvec, v)}
        est = factorization_estimate(free.size, A.nnz, True)
        c["predicted"] = est
        if N == colamd_at and name == "face":
            # what the symmetric-mode ordering replaced: SuperLU's default column ordering
            Ac = A.tocsc()
            lu, wall, cpu = timed(spla.splu, Ac)
            c["colamd"] = {"time": wall, "cpu": cpu, "factor_nnz": int(lu.L.nnz + lu.U.nnz)}
            t0 = time.process_time()
            spla.splu(Ac, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                      options={"SymmetricMode": True})
            c["colamd"]["cpu_symmetric"] = time.process_time() - t0
            del lu
        del A, opF
        runs = {}
        if est["bytes"] <= DIRECT_MAX_BYTES and est["seconds"] <= DIRECT_MAX_SECONDS:
            t0 = time.process_time()
            ud, info = solve(K, f, D, x, method="direct")
            runs["direct"] = {k: info[k] for k in ("time", "setup_time", "factor_nnz")}
            runs["direct"]["cpu"] = time.process_time() - t0
            ref = ud
        else:
            ref = None
        variants = {
            "cg/local": (K, dict(method="cg", basis=basis, model=model)),
            "cg/shear": (K, dict(method="cg", basis=basis, preconditioner=op.Ks)),
            "mf/shear": (op, dict(method="cg")),
            "mf/local": (op, dict(method="cg", preconditioner="local")),
        }
        for label, (KK, kw) in variants.items():
            t0 = time.process_time()
            uh, info = solve(KK, f, D, x, tol=1e-10, maxiter=5000, **kw)
            cpu = time.process_time() - t0
            if ref is None:
                ref = uh
            runs[label] = {"time": info["time"], "cpu": cpu, "setup_time": info["setup_time"],
                           "iterations": info["iterations"],
                           "rel_diff": float(np.linalg.norm(uh - ref) / np.linalg.norm(ref))}
        t0 = time.process_time()
        uh, info = solve(K, f, D, x, method="auto", basis=basis, model=model)
        runs["auto"] = {"method": info["method"], "reason": info["reason"], "time": info["time"],
                        "cpu": time.process_time() - t0, "iterations": info["iterations"]}
        c["runs"] = runs
        out["configs"][name] = c
        print(f"N={N} {name}: free={free.size} " + ", ".join(
            f"{k} {r['cpu']:.2f}s" + (f"/{r['iterations']}it" if r.get("iterations") else "")
            for k, r in runs.items()), file=sys.stderr, flush=True)
    out["peak_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out["load_end"] = os.getloadavg()[0]
    return out


def peak(N, what):
    """Peak resident MiB of a process that only assembles K or only builds the factors."""
    import skfem
    import nlfem
    from nlfem.matrix_free import matrix_free_operator
    basis = skfem.Basis(mesh(N), skfem.ElementVector(skfem.ElementTetP1()))
    model = nlfem.LPS(2.0 / N, LAM, MU)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    obj = nlfem.assemble(basis, model) if what == "assemble" else matrix_free_operator(basis, model)
    top = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    size = csr_bytes(obj) if what == "assemble" else obj.nbytes
    return {"peak_mib": top, "base_mib": base, "result_mib": size / 2 ** 20}


def run_peak(N, what):
    cmd = [sys.executable, __file__, "--peak", str(N), what]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if p.returncode != 0:
        raise RuntimeError(f"peak N={N} {what} failed:\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def run_case(N, face_max):
    cmd = [sys.executable, __file__, "--single", str(N), "--face-max", str(face_max)]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    sys.stderr.write(p.stderr)
    if p.returncode != 0:
        raise RuntimeError(f"case N={N} failed:\n{p.stderr[-3000:]}")
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["peak_assemble"] = run_peak(N, "assemble")
    out["peak_factors"] = run_peak(N, "factors")
    return out


# ------------------------------------------------------------------------------------------
# cost-model fit and the 32³ extrapolation
# ------------------------------------------------------------------------------------------

def fit(results):
    """Cost-model constants refitted from the measured direct and CG runs."""
    fills, lus, cgs, its, setups = [], [], [], [], []
    for r in results:
        setups.append(r["cpu_local"] / r["ndofs"])
        for name, c in r["configs"].items():
            n, nnz = c["free"], c["nnz_A"]
            d = c["runs"].get("direct")
            if d and n >= 2000:
                fills.append((n, (d["factor_nnz"] - nnz) / (n ** (4 / 3) * (nnz / n) ** (2 / 3))))
                lus.append(d["cpu"] / d["factor_nnz"] ** 1.5)
            g = c["runs"]["cg/local"]
            if name == "face":
                cgs.append((g["cpu"] - r["cpu_local"]) / (g["iterations"] * nnz))
            its.append((name, n, g["iterations"]))
    return {"FILL_C": float(max(f for _, f in fills)) if fills else None, "fills": sorted(fills),
            "LU_SECONDS": float(np.median(lus)) if lus else None,
            "CG_SECONDS_PER_NNZ": float(np.max(cgs)) if cgs else None,
            "SETUP_SECONDS_PER_DOF": float(np.max(setups)),
            "CG_ITERATIONS": int(max(i for _, _, i in its)), "iterations": its}


def free_pairs(N, reach_h):
    """Free nodes of the 2δ-layer configuration at N cells and their pairs within a reach."""
    import skfem
    from scipy.spatial import cKDTree
    from nlfem.loads import layer_dofs
    basis = skfem.Basis(mesh(N), skfem.ElementVector(skfem.ElementTetP1()))
    D = layer_dofs(basis, 4.0 / N)
    fnodes = np.setdiff1d(np.arange(basis.N), D)[0::3] // 3
    free = basis.mesh.p[:, fnodes].T
    h = 1.0 / N
    tree = cKDTree(free)
    pairs = tree.query_ball_point(free, reach_h * h, return_length=True).sum()
    return len(free), int(pairs)


def extrapolate(results, N=32):
    from nlfem.solvers import COST_MODEL, factorization_estimate
    big = max((r for r in results if "layer" in r["configs"]), key=lambda r: r["N"])
    c = big["configs"]["layer"]
    nfree_big, pairs_big = free_pairs(big["N"], 5.5)
    if 3 * nfree_big != c["free"]:
        raise RuntimeError(f"free-node count mismatch {3 * nfree_big} != {c['free']}")
    scale = c["nnz_A"] / (9.0 * pairs_big)          # measured nnz per counted pair block
    nfree, pairs = free_pairs(N, 5.5)
    nnz = 9.0 * pairs * scale
    n = 3 * nfree
    its_max = max(r["configs"][k]["runs"]["cg/local"]["iterations"] for r in results
                  for k in r["configs"])
    # the layer case's iterations grow with its free region: power law through the two largest
    lay = sorted((r["configs"]["layer"]["free"], r["configs"]["layer"]["runs"]["cg/local"]
                  ["iterations"]) for r in results if "layer" in r["configs"])[-2:]
    its_fit = its_max
    if len(lay) == 2 and lay[1][0] > lay[0][0]:
        b = np.log(lay[1][1] / lay[0][1]) / np.log(lay[1][0] / lay[0][0])
        its_fit = lay[1][1] * (3 * nfree / lay[1][0]) ** b
    its = int(np.ceil(max(its_max, its_fit)))
    # per nonzero and iteration: the largest face case, less its local-elasticity assembly
    fr = max((r for r in results if "face" in r["configs"]), key=lambda r: r["N"])
    g = fr["configs"]["face"]["runs"]["cg/local"]
    rate = (g["cpu"] - fr["cpu_local"]) / (g["iterations"] * fr["configs"]["face"]["nnz_A"])
    # setup: the local elasticity matrix on the whole mesh, linear in the dofs
    big_n = max(results, key=lambda r: r["N"])
    ndofs = 3 * (N + 1) ** 3
    setup = big_n["cpu_local"] * ndofs / big_n["ndofs"]
    est = factorization_estimate(n, nnz, True)
    col = [r["configs"]["face"]["colamd"] | {"sym": r["configs"]["face"]["runs"]["direct"]}
           for r in results if "colamd" in r["configs"].get("face", {})]
    colamd = None
    if col:
        cc = col[0]
        tr, fr_ = cc["cpu"] / cc["cpu_symmetric"], cc["factor_nnz"] / cc["sym"]["factor_nnz"]
        colamd = {"time_ratio": tr, "fill_ratio": fr_, "seconds": est["seconds"] * tr,
                  "bytes": 12.0 * (est["fill"] * fr_ + nnz)}
    return {"N": N, "free": n, "nnz_A": nnz, "iterations": its, "iterations_max": its_max,
            "iterations_fit": float(its_fit), "seconds_per_nnz_iter": rate,
            "setup_seconds": setup, "fit_from": fr["N"], "setup_from": big_n["N"],
            "cg_seconds": its * rate * nnz + setup, "direct_fill": est["fill"],
            "colamd": colamd,
            "direct_bytes": est["bytes"], "direct_seconds": est["seconds"],
            "model": dict(COST_MODEL)}


# ------------------------------------------------------------------------------------------
# rendering
# ------------------------------------------------------------------------------------------

def mib(b):
    return f"{b / 2 ** 20:,.0f}"


def render(results, fitted, ex):
    L = []
    L.append("# Solving at scale\n")
    L.append("Produced by `python benchmarks/bench_solve.py --write` (this page is generated; "
             "rerun it to update).  Unit cube, `MeshTet.init_tensor` with N cells per side, "
             "P1, δ = 2h, λ = 1.5, μ = 1, cubic manufactured solution; `layer`: u prescribed "
             "on the 2δ layer (as in the scale table of [performance](performance.md)), `face`: u prescribed on the face "
             "x = 0 only (free surfaces elsewhere).  Every case runs in a fresh process.  "
             "Times are **CPU seconds** of that process (`time.process_time`): the machine "
             "(2 cores) was shared with other jobs during the run (load average "
             + ", ".join(f"{r['N']}³: {r.get('load_start', float('nan')):.1f}–"
                         f"{r.get('load_end', float('nan')):.1f}" for r in results)
             + "), which inflates wall-clock times several-fold; the solvers are "
             "single-threaded, so their CPU time is their wall-clock time on an idle machine, "
             "and the two-threaded assembly's CPU time is about twice its idle wall-clock "
             "time.  The assembly columns follow `benchmarks/timing.py`: the local K is "
             "timed warm (one call discarded, then the fastest of 3 in the process), K and the "
             "factors are the fastest of 2 calls after a JIT warm-up on a tiny mesh (one "
             "process per N here).\n")
    L.append("## What solves what\n")
    col = [(r["N"], r["configs"]["face"]) for r in results
           if "colamd" in r["configs"].get("face", {})]
    colamd = ""
    if col:
        Nc, cc = col[0]
        colamd = (f" (SuperLU's default column ordering, which `solve` used before, took "
                  f"{cc['colamd']['cpu'] / cc['colamd']['cpu_symmetric']:.1f}× the CPU time with "
                  f"{cc['colamd']['factor_nnz'] / cc['runs']['direct']['factor_nnz']:.2f}× the "
                  f"fill on `face` at {Nc}³, {cc['free']:,} free dofs)")
    L.append("* `solve(K, f, D, method=\"direct\")`: SuperLU; for a symmetric K with minimum-degree "
             "ordering of A + Aᵀ and no pivoting, a Cholesky-like factorisation" + colamd + ".\n"
             "* `method=\"cg\"` (alias `\"amg-cg\"`): CG preconditioned by one pyamg "
             "smoothed-aggregation V-cycle with the six rigid motions as near-null space, "
             "built from `preconditioner=`: `\"local\"` (scikit-fem's local elasticity with "
             "the same λ(x), μ(x), restricted to the free dofs; cheap, and spectrally "
             "equivalent to the nonlocal matrix for fixed δ/h), `\"shear\"` (the nonlocal "
             "shear matrix K(μ, μ); fewer iterations, costlier setup), `\"system\"` (K "
             "itself) or a matrix of your own.\n"
             "* `matrix_free_operator(basis, model)`: `K(μ, μ) + Dᵀ diag(W(λ−μ)) D` as a "
             "`LinearOperator` from the stored shear matrix and θ map, solved with CG "
             "(`mf/shear` uses the stored K(μ, μ) for AMG).\n"
             "* `method=\"auto\"`: predicts the factor fill `nnz(A) + C n^(4/3) r^(2/3)` "
             "(n free dofs, r nonzeros a row; the nested-dissection growth of a 3D graph), "
             "its memory and time, and an AMG-CG time, and factors only when the factor fits "
             "in half the available memory and is predicted faster; `info[\"reason\"]` says "
             "why.\n")
    L.append("## Storage: assembled K against the matrix-free factors\n")
    L.append("Peak RSS: a process that only assembles K, or only builds the factors "
             "(`matrix_free_operator`); the benchmark process itself peaked at the last "
             "column.\n")
    L.append("| N | dofs | nnz(K) | K MiB | nnz(K(μ,μ)) | nnz(D) | factors MiB | assemble K "
             "CPU s | build factors CPU s | local K CPU s | peak RSS: assemble K | peak RSS: factors | "
             "peak RSS: benchmark |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        L.append(f"| {r['N']}³ | {r['ndofs']:,} | {r['nnz_K']:,} | {mib(r['bytes_K'])} | "
                 f"{r['nnz_Ks']:,} | {r['nnz_D']:,} | {mib(r['bytes_factors'])} | "
                 f"{r['cpu_assemble']:.1f} | {r['cpu_factors']:.1f} | {r['cpu_local']:.2f} | "
                 f"{r['peak_assemble']['peak_mib']:,.0f} | {r['peak_factors']['peak_mib']:,.0f} | "
                 f"{r['peak_mib']:,.0f} |")
    L.append("\nOn the free dofs (what the solvers store and apply):\n")
    L.append("| N | dofs fixed | free | nnz(A) | A MiB | factors MiB | matvec A CPU ms | "
             "matvec matrix-free CPU ms |")
    L.append("|---|---|---|---|---|---|---|---|")
    for r in results:
        for k, c in r["configs"].items():
            L.append(f"| {r['N']}³ | {k} | {c['free']:,} | {c['nnz_A']:,} | {mib(c['bytes_A'])} | "
                     f"{mib(c['bytes_factors'])} | {1e3 * c['matvec_A']:.1f} | "
                     f"{1e3 * c['matvec_mf']:.1f} |")
    L.append("\n## Solve times\n")
    L.append("CPU seconds of the whole `solve` call (condensation, checks, setup and "
             "iterations), iterations in "
             "brackets, tol = 1e-10; rel. diff = $\\lVert u - u_{\\mathrm{direct}}\\rVert / \\lVert u_{\\mathrm{direct}}\\rVert$ (the largest "
             "over the CG variants).  Direct solves predicted above "
             f"{DIRECT_MAX_BYTES / 2 ** 30:.1f} GiB or {DIRECT_MAX_SECONDS:.0f} s are skipped.  "
             "`cg/shear` is handed the K(μ, μ) stored with the factors (its assembly is in the "
             "build-factors column, not here; `preconditioner=\"shear\"` without it assembles "
             "K(μ, μ) first); `mf/*` solve through the matrix-free operator.\n")
    L.append("| N | dofs fixed | free | direct (factor nnz) | predicted fill, s | cg/local | "
             "cg/shear | mf/shear | mf/local | rel. diff | auto chose |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        for k, c in r["configs"].items():
            R = c["runs"]
            d = R.get("direct")
            ds = f"{d['cpu']:.2f} ({d['factor_nnz']:.3g})" if d else "skipped"
            cell = {v: f"{R[v]['cpu']:.2f} ({R[v]['iterations']})"
                    for v in ("cg/local", "cg/shear", "mf/shear", "mf/local")}
            diff = max(R[v]["rel_diff"] for v in cell)
            L.append(f"| {r['N']}³ | {k} | {c['free']:,} | {ds} | {c['predicted']['fill']:.3g}, "
                     f"{c['predicted']['seconds']:.2g} | {cell['cg/local']} | "
                     f"{cell['cg/shear']} | {cell['mf/shear']} | {cell['mf/local']} | "
                     f"{diff:.1e} | {R['auto']['method']} |")
    L.append("\n## Where the matrix-free operator wins and where it does not\n")
    last = results[-1]
    fr = max((r for r in results if "face" in r["configs"]), key=lambda r: r["N"])
    cf = fr["configs"]["face"]
    pa, pf = last["peak_assemble"]["peak_mib"], last["peak_factors"]["peak_mib"]
    def verdict(x):
        return "wins" if x < 1 else "loses"
    L.append(f"Measured at {last['N']}³ (ratios matrix-free / assembled; below 1 the matrix-free "
             "operator wins):\n")
    L.append("| what | matrix-free | assembled | ratio | |")
    L.append("|---|---|---|---|---|")
    rows = [("stored MiB", last["bytes_factors"] / 2 ** 20, last["bytes_K"] / 2 ** 20),
            ("build CPU s", last["cpu_factors"], last["cpu_assemble"]),
            ("peak RSS of the build, MiB", pf, pa),
            (f"matvec CPU ms (`face`, {fr['N']}³)", 1e3 * cf["matvec_mf"], 1e3 * cf["matvec_A"]),
            (f"CG solve CPU s (`face`, {fr['N']}³, shear AMG)", cf["runs"]["mf/shear"]["cpu"],
             cf["runs"]["cg/shear"]["cpu"])]
    for what, a, b in rows:
        L.append(f"| {what} | {a:,.1f} | {b:,.1f} | {a / b:.2f} | {verdict(a / b)} |")
    L.append("")
    L.append(
             f"At δ = 2h the θ map alone holds nnz(D)/nnz(K) = {last['nnz_D'] / last['nnz_K']:.2f} "
             "of K's nonzeros: each node carries 24 outer points (6 tetrahedra × 4) whose θ "
             "rows reach the nodes within about δ, while K's rows reach those within 2δ, and "
             "24·3 ≈ 9·2³ independently of δ/h, so with the order-2 outer rule the "
             "factors never store less than K.  The build avoids the dilatation assembly "
             "(its peak memory is in the table above; the θ map itself, "
             "`nlfem.core.factors.gradient_map`, peaks at about 1.9× its result, "
             "`benchmarks/profile_gradient_map.py`).  The matrix-free operator is therefore "
             "not the way to a faster or leaner solve at δ = 2h; AMG-CG on the assembled K "
             "is.\n")
    L.append("## Cost model and the 32³ extrapolation\n")
    m = ex["model"]

    def g3(v):
        return "–" if v is None else f"{v:.3g}"
    L.append("`solve(method=\"auto\")` uses `nlfem.solvers.COST_MODEL`: "
             f"FILL_C = {m['FILL_C']}, LU_SECONDS = {m['LU_SECONDS']:.3g}, CG_SECONDS_PER_NNZ = "
             f"{m['CG_SECONDS_PER_NNZ']:.3g}, CG_ITERATIONS = {m['CG_ITERATIONS']}, "
             f"SETUP_SECONDS_PER_DOF = {m['SETUP_SECONDS_PER_DOF']:.3g}.  Refitted from the runs "
             f"above: FILL_C = {g3(fitted['FILL_C'])} (the largest of "
             + ", ".join(f"{c:.2f} at {n:,} free dofs" for n, c in fitted["fills"])
             + f"), LU_SECONDS = {g3(fitted['LU_SECONDS'])} (median), CG_SECONDS_PER_NNZ = "
             f"{g3(fitted['CG_SECONDS_PER_NNZ'])} (`face` cases, local-elasticity assembly taken "
             f"out), SETUP_SECONDS_PER_DOF = {g3(fitted['SETUP_SECONDS_PER_DOF'])}, iterations "
             f"at most {fitted['CG_ITERATIONS']} (cg/local: "
             + ", ".join(f"{k} {n:,} free: {i}" for k, n, i in fitted["iterations"]) + ").\n")
    P = [f"**Extrapolation (not measured)** to the scale table's case ([performance](performance.md)), {ex['N']}³ cells, δ = 2h, "
         f"2δ layer: {ex['free']:,} free dofs, nnz(A) ≈ {ex['nnz_A']:.3g} (free-node pairs "
         f"within 2δ + 1.5h counted on the 32³ grid, scaled by the ratio measured at "
         f"{results[-1]['N']}³).  AMG-CG/local: {ex['iterations']} iterations (the larger "
         f"of the most measured, {ex['iterations_max']}, and the `layer` iterations "
         f"extrapolated by a power law in the free dofs through the two largest cases, "
         f"{ex['iterations_fit']:.0f}) × {ex['seconds_per_nnz_iter']:.3g} CPU s per nonzero "
         f"and iteration (`face` at {ex['fit_from']}³, its local-elasticity assembly taken "
         f"out) + {ex['setup_seconds']:.1f} s for the local elasticity matrix (measured at "
         f"{ex['setup_from']}³, scaled by the dofs) ≈ **{ex['cg_seconds']:.0f} s**.  The "
         f"direct factorisation is predicted at {ex['direct_fill']:.3g} factor nonzeros "
         f"({ex['direct_bytes'] / 2 ** 30:.1f} GiB) and {ex['direct_seconds']:.0f} s, so "
         "`auto` picks CG; FILL_C grows with n over the measured sizes, so this direct "
         "prediction is, if anything, low."]
    if ex["colamd"]:
        c = ex["colamd"]
        P.append(f"Cross-check against the issue's measurement of the old direct solve (column "
                 f"ordering) at 32³, 1,321 s and 11.7 GiB peak: the model times the "
                 f"column-ordering ratios measured here ({c['time_ratio']:.1f}× time, "
                 f"{c['fill_ratio']:.2f}× fill) gives {c['seconds']:.0f} s and "
                 f"{c['bytes'] / 2 ** 30:.1f} GiB for the factor and A alone.")
    P.append("The issue measured the 32³ assembly at 83 s (wall clock, idle machine): the "
             "extrapolated solve is inside the target (solve ≤ assembly); the lead's 32³ scale "
             "table is the measurement.")
    L.append("  ".join(P) + "\n")
    return "\n".join(L) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[12, 16, 20])
    ap.add_argument("--write", action="store_true", help="write docs/solvers.md")
    ap.add_argument("--render", action="store_true", help="only re-render docs from the JSON")
    ap.add_argument("--face-max", type=int, default=16,
                    help="largest N with the face-clamped configuration (default 16)")
    ap.add_argument("--single", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--peak", nargs=2, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.peak:
        print(json.dumps(peak(int(a.peak[0]), a.peak[1])))
        return
    if a.single:
        print(json.dumps(single(a.single, a.face_max)))
        return
    sys.path.insert(0, str(ROOT))
    if a.render:
        results = json.loads(JSON.read_text())
    else:
        results = [run_case(N, a.face_max) for N in a.sizes]
        JSON.write_text(json.dumps(results, indent=1))
    fitted = fit(results)
    ex = extrapolate(results)
    text = render(results, fitted, ex)
    print(text)
    if a.write or a.render:
        DOC.write_text(text)


if __name__ == "__main__":
    main()
