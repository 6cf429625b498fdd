"""Speed, memory and scale of the LPS assembly, and which quadrature rule is accurate.

Every measurement runs in a fresh subprocess (JIT compiled beforehand and cached on
disk), next to scikit-fem's local elasticity assembly on the same mesh in the same
process, so the *ratio* is meaningful on a shared machine; absolute seconds are not.
Results go to ``benchmarks/results/assembly_<section>.json``; ``--write`` composes
``docs/performance.md`` (and ``docs/img/performance.png``) from whatever sections have
results, so each section can be rerun on its own.

Sections::

    python benchmarks/bench_assembly.py speed      # ratio to local, δ = 2h, 3h; strategies (≈10 min)
    python benchmarks/bench_assembly.py scale      # 16³, 24³, 32³ cells: assemble + solve (≈15 min)
    python benchmarks/bench_assembly.py p2         # P2 on 8³ cells against local P2
    python benchmarks/bench_assembly.py accuracy   # quadrature sensitivity (padded patch test)
    python benchmarks/bench_assembly.py --write    # regenerate docs/performance.md from the results
    python benchmarks/bench_assembly.py speed --quick   # N = 8, 12 only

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
import subprocess
import sys
import time

import numpy as np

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


def _warm(strategy="rays", order=None, dirs=None, degree=1):
    import skfem
    import nlfem
    E = skfem.ElementTetP1() if degree == 1 else skfem.ElementTetP2()
    small = skfem.Basis(mesh(3), skfem.ElementVector(E))
    nlfem.assemble(small, nlfem.LPS(0.5, LAM, MU),
                   nlfem.Quadrature(strategy=strategy, outer_order=order, directions=dirs))


def _local_time(basis):
    import skfem
    from skfem.models.elasticity import linear_elasticity
    t0 = time.perf_counter()
    skfem.asm(linear_elasticity(LAM, MU), basis)
    return time.perf_counter() - t0


def _rss_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def one_speed(N, ratio, strategy, order, dirs, threads, lam_eq_mu, with_patch):
    """One row of the speed table (runs in a subprocess)."""
    import skfem
    import nlfem
    _warm(strategy, order, dirs)
    m = mesh(N)
    basis = skfem.Basis(m, skfem.ElementVector(skfem.ElementTetP1()))
    t_local = _local_time(basis)
    model = nlfem.LPS(ratio / N, MU if lam_eq_mu else LAM, MU)
    rss0 = _rss_mib()
    t0 = time.perf_counter()
    K = nlfem.assemble(basis, model,
                       nlfem.Quadrature(strategy=strategy, outer_order=order, directions=dirs),
                       options=nlfem.Options(threads=threads))
    t_asm = time.perf_counter() - t0
    out = dict(N=N, ratio=ratio, strategy=strategy, order=order, dirs=list(dirs),
               threads=threads, lam_eq_mu=lam_eq_mu, nelems=int(m.t.shape[1]),
               ndofs=int(basis.N), nnz=int(K.nnz), t_local=t_local, t_asm=t_asm,
               peak_mib=_rss_mib(), rss_before_mib=rss0)
    if with_patch:
        out["err_struct"], _ = patch_error(basis, K, model.horizon)
        del K
        mj = mesh(N, jitter=0.2)
        bj = skfem.Basis(mj, skfem.ElementVector(skfem.ElementTetP1()))
        Kj = nlfem.assemble(bj, model,
                            nlfem.Quadrature(strategy=strategy, outer_order=order, directions=dirs),
                            options=nlfem.Options(threads=threads))
        out["err_jitter"], _ = patch_error(bj, Kj, model.horizon)
    return out


def one_scale(N, threads):
    """One row of the scale table: assemble, solve (method="auto"), patch-test error."""
    import skfem
    import nlfem
    from nlfem.app.io import cost_estimate
    _warm()
    m = mesh(N)
    basis = skfem.Basis(m, skfem.ElementVector(skfem.ElementTetP1()))
    t_local = _local_time(basis)
    model = nlfem.LPS(2.0 / N, LAM, MU)
    est = cost_estimate(m, model.horizon)
    pp = patch_problem(basis, model.horizon)
    rss0 = _rss_mib()
    t0 = time.perf_counter()
    K = nlfem.assemble(basis, model, options=nlfem.Options(threads=threads))
    t_asm = time.perf_counter() - t0
    peak_asm = _rss_mib()
    csr_mib = (K.data.nbytes + K.indices.nbytes + K.indptr.nbytes) / 2 ** 20
    from nlfem.solve import l2_error, solve
    u, f, D, x = pp
    t0 = time.perf_counter()
    uh, info = solve(K, f, D, x, method="auto", basis=basis, model=model)
    t_solve = time.perf_counter() - t0
    err = l2_error(basis, uh, u, free_elements(basis, D))
    return dict(N=N, threads=threads, nelems=int(m.t.shape[1]), ndofs=int(basis.N),
                free=int(basis.N - D.size), nnz=int(K.nnz), csr_mib=csr_mib, t_local=t_local,
                t_asm=t_asm, rss_before_mib=rss0, peak_asm_mib=peak_asm,
                predicted_nnz=est["nnz_estimate"], predicted_peak_mib=est.get("assembly_peak_mib"),
                method=info["method"], reason=info.get("reason", ""),
                preconditioner=info.get("preconditioner"), iterations=int(info["iterations"]),
                t_solve=t_solve, residual=float(info["residual"]), peak_mib=_rss_mib(),
                err=err)


def one_p2(N, threads):
    import skfem
    import nlfem
    _warm(degree=2)
    m = mesh(N)
    basis = skfem.Basis(m, skfem.ElementVector(skfem.ElementTetP2()))
    t_local = _local_time(basis)
    t0 = time.perf_counter()
    K = nlfem.assemble(basis, nlfem.LPS(2.0 / N, LAM, MU), options=nlfem.Options(threads=threads))
    t_asm = time.perf_counter() - t0
    return dict(N=N, threads=threads, nelems=int(m.t.shape[1]), ndofs=int(basis.N),
                nnz=int(K.nnz), t_local=t_local, t_asm=t_asm, peak_mib=_rss_mib())


def subprocess_json(args):
    res = subprocess.run([sys.executable, __file__, "--one", json.dumps(args)],
                         capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(res.stderr[-3000:])
    return json.loads(res.stdout.strip().splitlines()[-1])


def run_one(spec):
    kind = spec.pop("kind")
    return {"speed": one_speed, "scale": one_scale, "p2": one_p2}[kind](**spec)


def save(section, rows):
    os.makedirs(RESULTS, exist_ok=True)
    meta = dict(machine=f"{platform.machine()}, {os.cpu_count()} CPUs, Python "
                        f"{platform.python_version()}", date=time.strftime("%Y-%m-%d %H:%M"),
                load=os.getloadavg()[0])
    path = os.path.join(RESULTS, f"assembly_{section}.json")
    tmp = path + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(dict(meta=meta, rows=rows), fh, indent=1)
    os.replace(tmp, path)


def load(section):
    path = os.path.join(RESULTS, f"assembly_{section}.json")
    if not os.path.exists(path):
        return None
    with open(path) as fh:
        return json.load(fh)


def section_speed(quick):
    Ns = (8, 12) if quick else (8, 12, 16)
    plan = [dict(N=N, ratio=r, name="rays o2 4x8 (default)") for r in (2.0, 3.0) for N in Ns]
    plan += [dict(N=N, ratio=2.0, name="indicator o2") for N in Ns[:2]]
    big = Ns[-1]
    plan += [dict(N=big, ratio=2.0, name=n) for n in ("rays o1 4x8", "rays o2 2x8", "rays o2 6x12")]
    plan += [dict(N=big, ratio=2.0, name="rays o2 4x8 (default)", threads=1),
             dict(N=big, ratio=2.0, name="rays o2 4x8 (default)", lam_eq_mu=True)]
    rows = []
    for p in plan:
        strategy, order, dirs = CASES[p["name"]]
        d = subprocess_json(dict(kind="speed", N=p["N"], ratio=p["ratio"], strategy=strategy,
                                 order=order, dirs=list(dirs), threads=p.get("threads", 2),
                                 lam_eq_mu=p.get("lam_eq_mu", False),
                                 with_patch=not p.get("lam_eq_mu", False)))
        d["name"] = p["name"]
        rows.append(d)
        print(f"{d['name']:22s} N={d['N']:3d} δ={d['ratio']:g}h thr={d['threads']} "
              f"λ=μ={d['lam_eq_mu']} local={d['t_local']:.2f}s nonlocal={d['t_asm']:.2f}s "
              f"({d['t_asm'] / d['t_local']:.1f}x) peak={d['peak_mib']:.0f}MiB", flush=True)
    save("speed", rows)


def section_scale(sizes):
    rows = []
    for N in sizes:
        d = subprocess_json(dict(kind="scale", N=N, threads=2))
        rows.append(d)
        print(f"N={N}: dofs={d['ndofs']} nnz={d['nnz']:,} asm={d['t_asm']:.1f}s "
              f"({d['t_asm'] / d['t_local']:.1f}x local) peak={d['peak_mib']:.0f}MiB "
              f"solve={d['method']} it={d['iterations']} {d['t_solve']:.1f}s err={d['err']:.3e}",
              flush=True)
        save("scale", rows)


def section_p2():
    rows = [subprocess_json(dict(kind="p2", N=8, threads=2))]
    print(rows[-1], flush=True)
    save("p2", rows)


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


def speed_table(rows):
    lines = ["| strategy | N | δ/h | threads | λ = μ | tets | nnz(K) | local asm [s] | "
             "nonlocal asm [s] | ratio | peak RSS [MiB] | patch L² (structured) | "
             "patch L² (jittered) |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['name']} | {r['N']} | {r['ratio']:g} | {r['threads']} | "
                     f"{'yes' if r['lam_eq_mu'] else 'no'} | {r['nelems']} | {r['nnz']:,} | "
                     f"{r['t_local']:.2f} | {r['t_asm']:.2f} | {r['t_asm'] / r['t_local']:.1f}× | "
                     f"{r['peak_mib']:.0f} | {fmt(r.get('err_struct'))} | "
                     f"{fmt(r.get('err_jitter'))} |")
    return "\n".join(lines)


def scale_table(rows):
    lines = ["| cells | tets | dofs | free dofs | nnz(K) | CSR [MiB] | asm [s] | ratio to local | "
             "assemble peak increase [MiB] (predicted) | process peak [MiB] | solve | "
             "iterations | solve [s] | patch L² |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        inc = r["peak_asm_mib"] - r["rss_before_mib"]
        pred = r.get("predicted_peak_mib")
        solver = r["method"] + (f" ({r['preconditioner']})" if r.get("preconditioner") else "")
        lines.append(f"| {r['N']}³ | {r['nelems']:,} | {r['ndofs']:,} | {r['free']:,} | "
                     f"{r['nnz']:,} | {r['csr_mib']:.0f} | {r['t_asm']:.1f} | "
                     f"{r['t_asm'] / r['t_local']:.1f}× | {inc:.0f} ({fmt(pred, '{:.0f}')}) | "
                     f"{r['peak_mib']:.0f} | {solver} | {r['iterations']} | {r['t_solve']:.1f} | "
                     f"{fmt(r['err'])} |")
    return "\n".join(lines)


def p2_table(rows):
    lines = ["| cells | tets | dofs | nnz(K) | local P2 asm [s] | nonlocal P2 asm [s] | ratio | "
             "peak RSS [MiB] |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['N']}³ | {r['nelems']} | {r['ndofs']:,} | {r['nnz']:,} | "
                     f"{r['t_local']:.2f} | {r['t_asm']:.2f} | {r['t_asm'] / r['t_local']:.1f}× | "
                     f"{r['peak_mib']:.0f} |")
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
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def _meta(res):
    m = res["meta"]
    return f"*{m['machine']}, {m['date']}, load average {m['load']:.1f} when the section started.*"


def write_page():
    parts = ["# Speed, memory and scale of the assembly", "",
             "Generated by `python benchmarks/bench_assembly.py --write` from the results of its "
             "sections (`speed`, `scale`, `p2`, `accuracy`; each reruns on its own, see the "
             "script's docstring). Every measurement runs in a fresh process next to "
             "scikit-fem's local elasticity assembly on the same mesh, so the ratio columns are "
             "the robust numbers on a shared machine. Unit cube, `MeshTet.init_tensor`, N cells "
             "per side (6 N³ tetrahedra), λ = 1.5, μ = 1, P1 unless stated; the patch test: "
             "cubic manufactured solution, b = −N u, u prescribed on every dof whose basis "
             "function reaches into the 2δ layer at the boundary, L² error on the elements whose "
             "vertices are all free (\"–\": none are).", ""]
    sp_ = load("speed")
    if sp_:
        parts += ["## Speed against local assembly", "", _meta(sp_), "", speed_table(sp_["rows"]),
                  "", "![error against time](img/performance.png)", ""]
        plot(sp_["rows"], os.path.join(DOCS, "img", "performance.png"))
    sc = load("scale")
    if sc:
        parts += ["## Scale: assemble and solve", "", _meta(sc), "",
                  "δ = 2h, 2 threads. \"assemble peak increase\" is the resident-set high-water "
                  "mark of `assemble` above the process before it, with the prediction of "
                  "`nlfem.app.io.cost_estimate` (`nlfem info`) in brackets; \"process peak\" "
                  "includes Python, the libraries, the mesh, the basis and the solve. The solve "
                  "is `nlfem.solve.solve(method=\"auto\")`.", "", scale_table(sc["rows"]), ""]
    p2 = load("p2")
    if p2:
        parts += ["## P2", "", _meta(p2), "", "δ = 2h, the P2 default rule (outer degree 4, 8×16 "
                  "rays, 3 radial points), 2 threads.", "", p2_table(p2["rows"]), ""]
    ac = load("accuracy")
    if ac:
        parts += ["## Quadrature sensitivity (which rule is accurate)", "", _meta(ac), "",
                  "Padded patch test (body: unit cube with 6 cells per side, a 2δ constraint "
                  "layer outside it, δ = 2h, interior vertices jittered by 0.2 h). A rule whose "
                  "numbers do not move when it is refined carries no visible quadrature error.",
                  "", accuracy_table(ac["rows"]), ""]
    parts += ["## Where the time goes", "",
              "See `benchmarks/profile_assembly.py` (phase timings of one assembly: horizon "
              "search, pattern, ray pass, y–y scatter, CSR finish) for the profile behind these "
              "numbers.", ""]
    with open(os.path.join(DOCS, "performance.md"), "w") as fh:
        fh.write("\n".join(parts))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sections", nargs="*", help="sections to run: speed, scale, p2, accuracy")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="speed: N = 8, 12 only")
    ap.add_argument("--sizes", type=int, nargs="+", default=[16, 24, 32], help="scale: N values")
    ap.add_argument("--write", action="store_true", help="regenerate docs/performance.md")
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(run_one(json.loads(a.one))))
        return
    bad = [s for s in a.sections if s not in ("speed", "scale", "p2", "accuracy")]
    if bad:
        ap.error(f"unknown section(s) {bad}; choose from speed, scale, p2, accuracy")
    for s in a.sections:
        if s == "speed":
            section_speed(a.quick)
        elif s == "scale":
            section_scale(a.sizes)
        elif s == "p2":
            section_p2()
        elif s == "accuracy":
            section_accuracy()
    if a.write:
        write_page()


if __name__ == "__main__":
    main()
