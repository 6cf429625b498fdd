"""Speed, memory and scale of the LPS assembly, and which quadrature rule is accurate.

Times are taken the one fair way of ``benchmarks/timing.py`` (issue 18 §1): the local
(scikit-fem) assembly warm — one call discarded, then the minimum of 3 calls in the same
process —, the nonlocal one the best of 2 calls after a JIT warm-up on a tiny mesh; every
table row runs in ``--processes`` (3) fresh processes of this script (``--one``), and the
tables print the spread (min–max) over them, each ratio taken within one process.  Next to
the times: the scattered additions into K per nonzero (:func:`nlfem.core.assembly.write_counts`)
and the rate of the dilatation part (its additions over the time it adds to the λ = μ
assembly, both measured in the same process).  Results go to
``benchmarks/results/assembly_<section>.json`` (``--results DIR`` elsewhere); ``--write``
composes ``docs/performance.md`` (and ``docs/img/performance.png``) from whatever sections
have results, so each section can be rerun on its own.

Sections (times: 2 idle cores, 3 processes)::

    python benchmarks/bench_assembly.py speed      # ratio to local, δ = 2h, 3h; strategies (≈40 min)
    python benchmarks/bench_assembly.py scale      # 16³-40³ cells, 32³ at δ = 3h: assemble + solve (≈45 min)
    python benchmarks/bench_assembly.py p2         # P2 on 8³ cells against local P2 (≈5 min)
    python benchmarks/bench_assembly.py profile    # phases at 16³, δ = 2h and 3h (≈10 min)
    python benchmarks/bench_assembly.py accuracy   # quadrature sensitivity (padded patch test)
    python benchmarks/bench_assembly.py --write    # regenerate docs/performance.md from the results
    python benchmarks/bench_assembly.py speed --quick   # N = 8, 12 only
    python benchmarks/bench_assembly.py speed --sizes 8 --processes 1 --results /tmp/r  # a dry run

Setup: the unit cube meshed with ``MeshTet.init_tensor`` at N cells per side (6 N³
tetrahedra), λ = 1.5, μ = 1.  The patch test: cubic manufactured solution, b = −N u, u
prescribed on every dof whose basis function reaches into the layer of width 2δ at the
boundary, L² error on the elements whose vertices are all free.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import timing  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
RESULTS = os.path.join(HERE, "results")
DOCS = os.path.join(HERE, "..", "docs")
LAM, MU = 1.5, 1.0

CASES = {
    # name: (strategy, outer_order, directions)
    "rays o2 4x8 (default)": ("rays", 2, (4, 8)),
    "rays o1 4x8": ("rays", 1, (4, 8)),
    "rays o2 2x8": ("rays", 2, (2, 8)),
    "rays o2 6x12": ("rays", 2, (6, 12)),
    "indicator o2": ("indicator", 2, (4, 8)),
    # the element-mean dilatation (Quadrature(dilatation="element")) with groups of 48
    "rays o2 4x8, θ element mean, groups 48": ("rays", 2, (4, 8), "element", 48),
}


def mesh(N, jitter=0.0, seed=0):
    import skfem
    g = np.linspace(0, 1, N + 1)
    m = skfem.MeshTet.init_tensor(g, g, g)
    if jitter:
        rng = np.random.default_rng(seed)
        p = m.p.copy()
        inner = ~((np.abs(p) < 1e-12) | (np.abs(p - 1) < 1e-12)).any(axis=0)
        p[:, inner] += jitter / N * rng.uniform(-1, 1, size=(3, inner.sum()))
        m = skfem.MeshTet(p, m.t)
    return m


def patch_problem(basis, delta):
    """(u exact, f, D, x) of the cubic patch test, or None when the layer leaves nothing free."""
    from nlfem.manufactured import cubic_field
    from nlfem.solve import body_force, interpolate, layer_dofs
    u = cubic_field(1)
    Nu = u.navier(LAM, MU)
    try:
        D = layer_dofs(basis, 2 * delta)
    except ValueError:
        return None
    if D.size >= basis.N:
        return None
    return u, body_force(basis, lambda X: -Nu(X)), D, interpolate(basis, u)


def free_elements(basis, D):
    free = np.setdiff1d(np.arange(basis.N), D)
    fnodes = np.zeros(basis.mesh.p.shape[1], bool)
    fnodes[np.unique(free // 3)] = True
    return np.flatnonzero(fnodes[basis.mesh.t].all(axis=0))


def patch_error(basis, K, delta, model=None, method="auto"):
    """(L² error on the free elements, solve info) of the patch test; (None, None) if empty."""
    from nlfem.solve import l2_error, solve
    pp = patch_problem(basis, delta)
    if pp is None:
        return None, None
    u, f, D, x = pp
    uh, info = solve(K, f, D, x, method=method, basis=basis, model=model)
    els = free_elements(basis, D)
    if els.size == 0:
        return None, info
    return l2_error(basis, uh, u, els), info


def _quad(strategy="rays", order=None, dirs=None, dilatation="points"):
    import nlfem
    return nlfem.Quadrature(strategy=strategy, outer_order=order,
                            directions=None if dirs is None else tuple(dirs),
                            dilatation=dilatation)


def _basis(N, degree=1, jitter=0.0):
    import skfem
    E = skfem.ElementTetP1() if degree == 1 else skfem.ElementTetP2()
    return skfem.Basis(mesh(N, jitter), skfem.ElementVector(E))


def _rss_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def one_speed(N, ratio, strategy, order, dirs, threads, lam_eq_mu, with_patch, process=0,
              shear_split=False, dilatation="points", group_size=None):
    """One row of the speed table in this (fresh) process.

    Warm local time, best-of-2 nonlocal time, the write counts; with ``shear_split`` also
    the λ = μ assembly (best of 2) and the rate of the dilatation part; the patch-test
    errors (deterministic) only in process 0.
    """
    import nlfem
    timing.jit_warmup(1, _quad(strategy, order, dirs, dilatation), threads)
    basis = _basis(N)
    t_local = timing.warm_local(basis, LAM, MU).wall
    model = nlfem.LPS(ratio / N, MU if lam_eq_mu else LAM, MU)
    quad = _quad(strategy, order, dirs, dilatation)
    opts = nlfem.Options(threads=threads, group_size=group_size)
    rss0 = _rss_mib()
    tm = timing.best_of(lambda: nlfem.assemble(basis, model, quad, options=opts))
    K = tm.value
    out = dict(N=N, ratio=ratio, strategy=strategy, order=order, dirs=list(dirs),
               threads=threads, lam_eq_mu=lam_eq_mu, nelems=int(basis.mesh.t.shape[1]),
               ndofs=int(basis.N), nnz=int(K.nnz), t_local=t_local, t_asm=tm.wall,
               t_asm_calls=tm.walls, peak_mib=_rss_mib(), rss_before_mib=rss0)
    if with_patch and process == 0:
        out["err_struct"], _ = patch_error(basis, K, model.horizon)
    del K, tm
    if with_patch and process == 0:
        bj = _basis(N, jitter=0.2)
        Kj = nlfem.assemble(bj, model, quad, options=opts)
        out["err_jitter"], _ = patch_error(bj, Kj, model.horizon)
        del Kj
    c = timing.write_counts(basis, model, quad, threads, group_size)
    out.update(writes=c["total"], writes_dil=c["dilatation"], writes_per_nnz=c["total"] / out["nnz"])
    if shear_split and not lam_eq_mu:
        shear = nlfem.LPS(model.horizon, MU, MU)
        ts = timing.best_of(lambda: nlfem.assemble(basis, shear, quad, options=opts)).wall
        out["t_shear"] = ts
        out["dil_rate"] = c["dilatation"] / (out["t_asm"] - ts) if out["t_asm"] > ts else None
    return out


def one_scale(N, threads, process=0, ratio=2.0, calls=timing.NONLOCAL_CALLS):
    """One row of the scale table: assemble (best of ``calls``), solve (method="auto"),
    patch-test error, at δ = ``ratio`` h."""
    import nlfem
    from nlfem.app.io import cost_estimate
    from nlfem.solve import l2_error, solve
    timing.jit_warmup(1, None, threads)
    basis = _basis(N)
    t_local = timing.warm_local(basis, LAM, MU).wall
    model = nlfem.LPS(ratio / N, LAM, MU)
    est = cost_estimate(basis.mesh, model.horizon)
    pp = patch_problem(basis, model.horizon)
    opts = nlfem.Options(threads=threads)
    rss0 = _rss_mib()
    tm = timing.best_of(lambda: nlfem.assemble(basis, model, options=opts), calls)
    K, t_asm = tm.value, tm.wall
    del tm
    peak_asm = _rss_mib()
    csr_mib = (K.data.nbytes + K.indices.nbytes + K.indptr.nbytes) / 2 ** 20
    if pp is None:                                    # the 2δ layer covers the mesh
        uh, D, info, t_solve, err = None, np.arange(basis.N), dict(method="–", iterations=0,
                                                                   residual=0.0), None, None
    else:
        u, f, D, x = pp
        t0 = time.perf_counter()
        uh, info = solve(K, f, D, x, method="auto", basis=basis, model=model)
        t_solve = time.perf_counter() - t0
        els = free_elements(basis, D)
        err = l2_error(basis, uh, u, els) if els.size else None
    out = dict(N=N, ratio=ratio, calls=calls, threads=threads, nelems=int(basis.mesh.t.shape[1]),
               ndofs=int(basis.N), free=int(basis.N - D.size), nnz=int(K.nnz), csr_mib=csr_mib,
               t_local=t_local,
               t_asm=t_asm, rss_before_mib=rss0, peak_asm_mib=peak_asm,
               predicted_nnz=est["nnz_estimate"], predicted_peak_mib=est.get("assembly_peak_mib"),
               method=info["method"], reason=info.get("reason", ""),
               preconditioner=info.get("preconditioner"), iterations=int(info["iterations"]),
               t_solve=t_solve, residual=float(info["residual"]), peak_mib=_rss_mib(), err=err)
    del K, uh
    c = timing.write_counts(basis, model, None, threads)
    out.update(writes=c["total"], writes_per_nnz=c["total"] / out["nnz"])
    return out


def one_p2(N, threads, process=0):
    """One row of the P2 table: warm local P2, best-of-2 nonlocal P2, write counts."""
    import nlfem
    timing.jit_warmup(2, None, threads)
    basis = _basis(N, degree=2)
    t_local = timing.warm_local(basis, LAM, MU).wall
    model = nlfem.LPS(2.0 / N, LAM, MU)
    opts = nlfem.Options(threads=threads)
    tm = timing.best_of(lambda: nlfem.assemble(basis, model, options=opts))
    out = dict(N=N, threads=threads, nelems=int(basis.mesh.t.shape[1]), ndofs=int(basis.N),
               nnz=int(tm.value.nnz), t_local=t_local, t_asm=tm.wall, peak_mib=_rss_mib())
    del tm
    c = timing.write_counts(basis, model, None, threads)
    out.update(writes=c["total"], writes_per_nnz=c["total"] / out["nnz"])
    return out


def one_profile(N, ratio, threads, process=0):
    """The phase profile of profile_assembly.py (best of 2 per λ) in this process."""
    import profile_assembly
    return profile_assembly.profile(N, ratio, threads)


def run_one(spec):
    kind = spec.pop("kind")
    return {"speed": one_speed, "scale": one_scale, "p2": one_p2,
            "profile": one_profile}[kind](**spec)


#: fresh processes per row (``--processes``) and where the results go (``--results``)
SETTINGS = dict(processes=timing.PROCESSES, results=RESULTS, docs=DOCS)


def fresh(spec, keys=("t_local", "t_asm")):
    """The row of ``spec`` measured in SETTINGS["processes"] fresh processes, combined."""
    runs = timing.fresh_runs(__file__, spec, SETTINGS["processes"])
    return timing.combine(runs, keys)


def save(section, rows):
    results = SETTINGS["results"]
    os.makedirs(results, exist_ok=True)
    meta = dict(machine=f"{platform.machine()}, {os.cpu_count()} CPUs, Python "
                        f"{platform.python_version()}", date=time.strftime("%Y-%m-%d %H:%M"),
                load=os.getloadavg()[0], processes=SETTINGS["processes"],
                local_calls=timing.LOCAL_CALLS, nonlocal_calls=timing.NONLOCAL_CALLS)
    path = os.path.join(results, f"assembly_{section}.json")
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(dict(meta=meta, rows=rows), fh, indent=1)
    os.replace(tmp, path)


def load(section):
    path = os.path.join(SETTINGS["results"], f"assembly_{section}.json")
    if not os.path.exists(path):
        return None
    with open(path) as fh:
        return json.load(fh)


def _s(row, key, fmt="{:.2f}", suffix=""):
    vals = timing.runs_of(row, key)
    if key == "x_local" and all(v is None for v in vals) and row.get("t_local"):
        vals = [row["t_asm"] / row["t_local"]]           # results from before the fair rule
    return timing.fmt_spread(vals, fmt, suffix)


def section_speed(quick, sizes=None, resume=False):
    Ns = tuple(sizes) if sizes else ((8, 12) if quick else (8, 12, 16))
    plan = [dict(N=N, ratio=r, name="rays o2 4x8 (default)", shear_split=True)
            for r in (2.0, 3.0) for N in Ns]
    plan += [dict(N=N, ratio=2.0, name="indicator o2") for N in Ns[:2]]
    big = Ns[-1]
    plan += [dict(N=big, ratio=2.0, name=n) for n in ("rays o1 4x8", "rays o2 2x8", "rays o2 6x12")]
    plan += [dict(N=big, ratio=r, name="rays o2 4x8, θ element mean, groups 48") for r in (2.0, 3.0)]
    plan += [dict(N=big, ratio=2.0, name="rays o2 4x8 (default)", threads=1),
             dict(N=big, ratio=2.0, name="rays o2 4x8 (default)", lam_eq_mu=True)]
    done = [r for r in (load("speed") or {}).get("rows", []) if "t_asm_runs" in r] \
        if resume else []

    def key_of(r):
        return r["N"], r["ratio"], r["name"], r["threads"], r["lam_eq_mu"]

    rows = []

    def keep():
        """Save the rows so far and every measured row not reached yet (an interrupted
        --resume loses nothing)."""
        have = {key_of(r) for r in rows}
        save("speed", rows + [r for r in done if key_of(r) not in have])

    for p in plan:
        strategy, order, dirs, *extra = CASES[p["name"]]
        dil, gsize = extra if extra else ("points", None)
        key = (p["N"], p["ratio"], p["name"], p.get("threads", 2), p.get("lam_eq_mu", False))
        old = [r for r in done if key_of(r) == key]
        if old:                                         # --resume: measured already
            rows.append(old[0])
            continue
        d = fresh(dict(kind="speed", N=p["N"], ratio=p["ratio"], strategy=strategy,
                       order=order, dirs=list(dirs), threads=p.get("threads", 2),
                       dilatation=dil, group_size=gsize,
                       lam_eq_mu=p.get("lam_eq_mu", False),
                       with_patch=not p.get("lam_eq_mu", False),
                       shear_split=p.get("shear_split", False)),
                  keys=("t_local", "t_asm", "t_shear", "dil_rate"))
        d["name"] = p["name"]
        rows.append(d)
        print(f"{d['name']:22s} N={d['N']:3d} δ={d['ratio']:g}h thr={d['threads']} "
              f"λ=μ={d['lam_eq_mu']} local={_s(d, 't_local')}s nonlocal={_s(d, 't_asm')}s "
              f"ratio={_s(d, 'x_local', '{:.1f}', 'x')} writes/nnz={d['writes_per_nnz']:.0f} "
              f"dil={_s(d, 'dil_rate', '{:.2e}')} add/s peak={d['peak_mib']:.0f}MiB", flush=True)
        keep()
    keep()


#: the scale table's rows: (N, δ/h, fresh processes or None for ``--processes``, nonlocal
#: calls per process); the two largest run once in one process (issue 18 §5: 40³ at δ = 2h,
#: 32³ at δ = 3h, each about 3·10⁸ nonzeros and 10 minutes)
SCALE_PLAN = ((16, 2.0, None, 2), (24, 2.0, None, 2), (32, 2.0, None, 2), (40, 2.0, 1, 1),
              (32, 3.0, 1, 1))


def section_scale(sizes=None):
    plan = SCALE_PLAN if sizes is None else [(N, 2.0, None, 2) for N in sizes]
    rows = []
    for N, ratio, procs, calls in plan:
        keep = SETTINGS["processes"]
        if procs:
            SETTINGS["processes"] = procs
        try:
            d = fresh(dict(kind="scale", N=N, threads=2, ratio=ratio, calls=calls),
                      keys=("t_local", "t_asm", "t_solve"))
        finally:
            SETTINGS["processes"] = keep
        rows.append(d)
        print(f"N={N} δ={ratio:g}h: dofs={d['ndofs']} nnz={d['nnz']:,} asm={_s(d, 't_asm', '{:.1f}')}s "
              f"({_s(d, 'x_local', '{:.1f}', 'x')} local) writes/nnz={d['writes_per_nnz']:.0f} "
              f"peak={d['peak_mib']:.0f}MiB solve={d['method']} it={d['iterations']} "
              f"{_s(d, 't_solve', '{:.1f}')}s err={fmt(d['err'])}", flush=True)
        save("scale", rows)


def section_p2(sizes=(8,)):
    rows = []
    for N in sizes:
        d = fresh(dict(kind="p2", N=N, threads=2))
        rows.append(d)
        print(f"P2 N={N}: local={_s(d, 't_local')}s nonlocal={_s(d, 't_asm')}s "
              f"ratio={_s(d, 'x_local', '{:.1f}', 'x')} writes/nnz={d['writes_per_nnz']:.0f}",
              flush=True)
        save("p2", rows)


PROFILE_KEYS = ("total", "t_local", "reach", "block_pattern", "pass2", "add_private",
                "scatter_yy", "csr", "other")


def section_profile(Ns=(16,), ratios=(2.0, 3.0), threads=2):
    rows = []
    for N, ratio in [(N, r) for N in Ns for r in ratios]:
        runs = timing.fresh_runs(__file__, dict(kind="profile", N=N, ratio=ratio, threads=threads),
                                 SETTINGS["processes"])
        row = dict(runs[0])
        for lam in ("dil", "shear"):
            row[lam] = timing.combine([r[lam] for r in runs], PROFILE_KEYS,
                                      ratios=(("x_local", "total", "t_local"),))
        row["dil_rate_runs"] = [r["dil_rate"] for r in runs]
        row["dil_rate"] = timing.spread(row["dil_rate_runs"])[0]
        row["processes"] = len(runs)
        rows.append(row)
        print(profile_table([row]), flush=True)
        save("profile", rows)


ACCURACY = [("rays", 2, (4, 8)), ("rays", 2, (8, 16)), ("rays", 4, (8, 16)), ("rays", 3, (4, 8)),
            ("rays", 2, (3, 6)), ("rays", 2, (2, 8)), ("rays", 1, (4, 8)), ("indicator", 2, (4, 8))]


def section_accuracy(n=6, ratio=2.0):
    sys.path.insert(0, os.path.join(HERE, "..", "tests"))
    from test_assembly import _patch
    rows = []
    for strategy, order, dirs in ACCURACY:
        r = _patch(n, ratio, jitter=0.2, strategy=strategy, outer_order=order, directions=dirs)
        rows.append(dict(strategy=strategy, order=order, dirs=list(dirs), err=r["err"],
                         nodal=r["nodal"]))
        print(rows[-1], flush=True)
    r = _patch(n, ratio, jitter=0.2)
    rows.append(dict(strategy="local P1 (scikit-fem)", err=r["local"]))
    save("accuracy", rows)


def fmt(v, f="{:.3e}"):
    return "–" if v is None else f.format(v)


def _wpn(r):
    v = r.get("writes_per_nnz")
    return "–" if v is None else f"{v:.0f}"


def speed_table(rows):
    lines = ["| strategy | N | δ/h | threads | λ = μ | tets | nnz(K) | writes / nnz | "
             "local asm [s] | nonlocal asm [s] | ratio | dilatation [10⁸ add/s] | "
             "peak RSS [MiB] | patch L² (structured) | patch L² (jittered) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        rate = [None if v is None else v / 1e8 for v in timing.runs_of(r, "dil_rate")]
        lines.append(f"| {r['name']} | {r['N']} | {r['ratio']:g} | {r['threads']} | "
                     f"{'yes' if r['lam_eq_mu'] else 'no'} | {r['nelems']} | {r['nnz']:,} | "
                     f"{_wpn(r)} | {_s(r, 't_local')} | {_s(r, 't_asm')} | "
                     f"{_s(r, 'x_local', '{:.1f}', '×')} | {timing.fmt_spread(rate, '{:.2f}')} | "
                     f"{r['peak_mib']:.0f} | {fmt(r.get('err_struct'))} | "
                     f"{fmt(r.get('err_jitter'))} |")
    return "\n".join(lines)


def scale_table(rows):
    lines = ["| cells | δ/h | tets | dofs | free dofs | nnz(K) | writes / nnz | CSR [MiB] | "
             "asm [s] | ratio to local | assemble peak increase [MiB] (predicted) | "
             "process peak [MiB] | solve | iterations | solve [s] | patch L² | processes × calls |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        inc = r["peak_asm_mib"] - r["rss_before_mib"]
        pred = r.get("predicted_peak_mib")
        solver = r["method"] + (f" ({r['preconditioner']})" if r.get("preconditioner") else "")
        lines.append(f"| {r['N']}³ | {r.get('ratio', 2.0):g} | {r['nelems']:,} | {r['ndofs']:,} | "
                     f"{r['free']:,} | "
                     f"{r['nnz']:,} | {_wpn(r)} | {r['csr_mib']:.0f} | {_s(r, 't_asm', '{:.1f}')} | "
                     f"{_s(r, 'x_local', '{:.1f}', '×')} | {inc:.0f} ({fmt(pred, '{:.0f}')}) | "
                     f"{r['peak_mib']:.0f} | {solver} | {r['iterations']} | "
                     f"{_s(r, 't_solve', '{:.1f}')} | {fmt(r['err'])} | "
                     f"{r.get('processes', 1)} × {r.get('calls', timing.NONLOCAL_CALLS)} |")
    return "\n".join(lines)


def p2_table(rows):
    lines = ["| cells | tets | dofs | nnz(K) | writes / nnz | local P2 asm [s] | "
             "nonlocal P2 asm [s] | ratio | peak RSS [MiB] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['N']}³ | {r['nelems']} | {r['ndofs']:,} | {r['nnz']:,} | {_wpn(r)} | "
                     f"{_s(r, 't_local')} | {_s(r, 't_asm')} | {_s(r, 'x_local', '{:.1f}', '×')} | "
                     f"{r['peak_mib']:.0f} |")
    return "\n".join(lines)


def profile_table(rows):
    """The phases of profile_assembly.py, one column pair (λ ≠ μ, λ = μ) per case."""
    import profile_assembly as pa
    head = "| phase |" + "".join(f" {r['N']}³, δ = {r['ratio']:g}h, λ = 1.5 [s] | "
                                 f"{r['N']}³, δ = {r['ratio']:g}h, λ = μ [s] |" for r in rows)
    lines = [head, "|---|" + "---|---|" * len(rows)]

    def cells(key, fmt_="{:.2f}", scale=1.0):
        out = ""
        for r in rows:
            for lam in ("dil", "shear"):
                v = [None if x is None else x * scale for x in timing.runs_of(r[lam], key)]
                out += f" {timing.fmt_spread(v, fmt_)} |"
        return out

    for k, label in pa.PHASES:
        lines.append(f"| {label} |" + cells(k))
    lines.append("| total |" + cells("total"))
    lines.append("| ratio to warm local |" + cells("x_local", "{:.1f}"))
    lines.append("| nnz(K) |" + "".join(f" {r['dil']['nnz']:,} | {r['shear']['nnz']:,} |"
                                       for r in rows))
    lines.append("| additions into K |" + "".join(f" {r['dil']['writes']:.3g} | "
                                                 f"{r['shear']['writes']:.3g} |" for r in rows))
    lines.append("| writes per nonzero |" + "".join(f" {r['dil']['writes_per_nnz']:.0f} | "
                                                   f"{r['shear']['writes_per_nnz']:.0f} |"
                                                   for r in rows))
    lines.append("| dilatation rate [10⁸ add/s] |" + "".join(
        f" {timing.fmt_spread([None if v is None else v / 1e8 for v in timing.runs_of(r, 'dil_rate')])}"
        " | – |" for r in rows))
    return "\n".join(lines)


def accuracy_table(rows):
    lines = ["| strategy | outer order | directions | L² error (body) | max nodal error (free dofs) |",
             "|---|---|---|---|---|"]
    for r in rows:
        if "dirs" in r:
            lines.append(f"| {r['strategy']} | {r['order']} | {r['dirs'][0]}×{r['dirs'][1]} | "
                         f"{r['err']:.4e} | {r['nodal']:.3e} |")
        else:
            lines.append(f"| {r['strategy']} | – | – | {r['err']:.4e} | – |")
    return "\n".join(lines)


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for name in CASES:
        for ratio, mk in ((2.0, "o"), (3.0, "s")):
            rr = [r for r in rows if r["name"] == name and r["ratio"] == ratio
                  and r.get("err_jitter") is not None and r["threads"] == 2]
            if rr:
                ax.loglog([r["t_asm"] for r in rr], [r["err_jitter"] for r in rr], mk + "-",
                          label=f"{name}, δ={ratio:g}h")
    ax.set_xlabel("assembly time [s]")
    ax.set_ylabel("patch-test L² error (jittered mesh, free elements)")
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def _meta(res):
    m = res["meta"]
    return f"*{m['machine']}, {m['date']}, load average {m['load']:.1f} when the section started.*"


def _how(res):
    """The timing rule of a section (from its meta; old results: one process, cold local)."""
    m = res["meta"]
    if "processes" not in m:
        return ("Measured before issue 18 with one process per row and the first (cold) local "
                "assembly: the ratios are too low; rerun the section.")
    return timing.caption(m["processes"], m["local_calls"], m["nonlocal_calls"])


WRITES = ("\"writes / nnz\": the scattered additions into K that the assembly makes "
          "(`nlfem.core.assembly.write_counts`: per outer element 18 · nloc · r for the shear "
          "rows and their mirrors, r the size of its reach set; per element 9 · nloc² for the "
          "y–y blocks; per dilatation group of `DEFAULT_GROUP_SIZE` neighbouring elements 9 "
          "for every pair of dofs that one of its elements reaches both of) divided by nnz(K).")


def write_page():
    parts = ["# Speed, memory and scale of the assembly", "",
             "Generated by `python benchmarks/bench_assembly.py --write` from the results of its "
             "sections (`speed`, `scale`, `p2`, `profile`, `accuracy`; each reruns on its own, "
             "see the script's docstring) and of `python benchmarks/work_precision.py --write` "
             "(the work–precision diagram). Every timed row runs in fresh processes next to "
             "scikit-fem's local elasticity assembly on the same mesh, timed by the one rule of "
             "`benchmarks/timing.py` (stated above each table). Unit cube, "
             "`MeshTet.init_tensor`, N cells per side (6 N³ tetrahedra), λ = 1.5, μ = 1, P1 "
             "unless stated; the patch test: cubic manufactured solution, b = −N u, u "
             "prescribed on every dof whose basis function reaches into the 2δ layer at the "
             "boundary, L² error on the elements whose vertices are all free (\"–\": none are).",
             ""]
    sp_ = load("speed")
    if sp_:
        parts += ["## Speed against local assembly", "", _meta(sp_), "", _how(sp_), "",
                  WRITES + " \"dilatation\": the dilatation form's additions divided by the "
                  "time it adds to the assembly (best λ = 1.5 call less best λ = μ call, same "
                  "process; default rule, 2 threads only). Peak RSS and the patch errors: "
                  "the first process.", "", speed_table(sp_["rows"]),
                  "", "![error against time](img/performance.png)", ""]
        os.makedirs(os.path.join(SETTINGS["docs"], "img"), exist_ok=True)
        plot(sp_["rows"], os.path.join(SETTINGS["docs"], "img", "performance.png"))
    sc = load("scale")
    if sc:
        parts += ["## Scale: assemble and solve", "", _meta(sc), "", _how(sc), "",
                  "δ = 2h unless the δ/h column says 3, 2 threads; the two largest rows (40³ at "
                  "δ = 2h, 32³ at δ = 3h) run in one process with one assembly call, the others "
                  "as the rule above (last column). \"assemble peak increase\" is the resident-set high-water "
                  "mark of `assemble` above the process before it, with the prediction of "
                  "`nlfem.app.io.cost_estimate` (`nlfem info`) in brackets; \"process peak\" "
                  "includes Python, the libraries, the mesh, the basis and the solve (both from "
                  "the first process). The solve is `nlfem.solve.solve(method=\"auto\")`, timed "
                  "once per process. " + WRITES, "", scale_table(sc["rows"]), ""]
    p2 = load("p2")
    if p2:
        parts += ["## P2", "", _meta(p2), "", _how(p2), "",
                  "δ = 2h, the P2 default rule (outer degree 4, 8×16 rays, 3 radial points), "
                  "2 threads. " + WRITES, "", p2_table(p2["rows"]), ""]
    ac = load("accuracy")
    if ac:
        parts += ["## Quadrature sensitivity (which rule is accurate)", "", _meta(ac), "",
                  "Padded patch test (body: unit cube with 6 cells per side, a 2δ constraint "
                  "layer outside it, δ = 2h, interior vertices jittered by 0.2 h). A rule whose "
                  "numbers do not move when it is refined carries no visible quadrature error.",
                  "", accuracy_table(ac["rows"]), ""]
    import work_precision
    if os.path.exists(work_precision.JSON):
        with open(work_precision.JSON) as fh:
            parts += work_precision.section(json.load(fh))
    parts += ["## Where the time goes", ""]
    pr = load("profile")
    if pr:
        parts += [_meta(pr), "", _how(pr).replace("Every row runs", "Every case runs"), "",
                  "`python benchmarks/profile_assembly.py N δ/h threads` wraps the functions "
                  "that implement the phases of one assembly and times them (wall clock, the "
                  "phases of the fastest of the 2 calls): pass 1 (the horizon search), the block "
                  "pattern, pass 2 (the ray kernels on the threads: ray walks, shear and "
                  "dilatation accumulation and their additions into K), the merge of the "
                  "workers' private rows, the y–y scatter and the CSR finish; λ = μ has no "
                  "dilatation form. \"dilatation rate\": the dilatation form's additions divided "
                  "by the pass-2 time it adds (λ = 1.5 less λ = μ). " + WRITES, "",
                  profile_table(pr["rows"]), ""]
        import flop_bound
        if os.path.exists(flop_bound.JSON):
            with open(flop_bound.JSON) as fh:
                parts += flop_bound.section(json.load(fh))
    else:
        parts += ["See `benchmarks/profile_assembly.py` (phase timings of one assembly: horizon "
                  "search, pattern, ray pass, y–y scatter, CSR finish) for the profile behind "
                  "these numbers.", ""]
    import fixed_horizon
    if os.path.exists(fixed_horizon.JSON):
        with open(fixed_horizon.JSON) as fh:
            parts += [f"## {fixed_horizon.HEADING}", "",
                      fixed_horizon.block(json.load(fh)).rstrip("\n"), ""]
    with open(os.path.join(SETTINGS["docs"], "performance.md"), "w") as fh:
        fh.write("\n".join(parts))


SECTIONS = ("speed", "scale", "p2", "profile", "accuracy")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sections", nargs="*", help="sections to run: " + ", ".join(SECTIONS))
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="speed: N = 8, 12 only")
    ap.add_argument("--sizes", type=int, nargs="+", default=None,
                    help="N values (speed: 8 12 16, scale: 16 24 32, p2: 8, profile: 16)")
    ap.add_argument("--processes", type=int, default=timing.PROCESSES,
                    help=f"fresh processes per row (default {timing.PROCESSES})")
    ap.add_argument("--results", default=RESULTS, help="folder of the JSON results")
    ap.add_argument("--write", action="store_true", help="regenerate docs/performance.md")
    ap.add_argument("--resume", action="store_true",
                    help="speed: keep the rows already in the results, measure the rest")
    ap.add_argument("--docs", default=DOCS, help="folder --write writes performance.md (and "
                    "img/performance.png) into (default docs/)")
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(run_one(json.loads(a.one))))
        return
    bad = [s for s in a.sections if s not in SECTIONS]
    if bad:
        ap.error(f"unknown section(s) {bad}; choose from {', '.join(SECTIONS)}")
    SETTINGS.update(processes=a.processes, results=a.results, docs=a.docs)
    for s in a.sections:
        if s == "speed":
            section_speed(a.quick, a.sizes, a.resume)
        elif s == "scale":
            section_scale(a.sizes)
        elif s == "p2":
            section_p2(a.sizes or [8])
        elif s == "profile":
            section_profile(a.sizes or [16])
        elif s == "accuracy":
            section_accuracy()
    if a.write:
        write_page()


if __name__ == "__main__":
    main()
