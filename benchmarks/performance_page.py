"""docs/performance.md from the stored results: the page and every section of it.

Shared by ``bench_assembly.py`` (its sections measure the speed, scale, P2, profile and
accuracy tables; ``--write`` writes the page) and ``work_precision.py`` (its measured rows
make the work–precision section; ``--write`` writes the page too), so that neither script
imports the other: the case and method tables both measure and render live here, with the
renderers, and :func:`write_page` reads every section's JSON (those of
``fixed_horizon.py`` and ``flop_bound.py`` too).  Nothing here measures anything.
"""
from __future__ import annotations

import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import timing  # noqa: E402

RESULTS = os.path.join(HERE, "results")
DOCS = os.path.join(HERE, "..", "docs")
#: the work–precision results (``work_precision.py --write``)
JSON = os.path.join(HERE, "work_precision.json")

#: fresh processes per row (``--processes``) and where the results go (``--results``), and
#: where the page is written (``--docs``); ``bench_assembly.py`` sets them from its arguments
SETTINGS = dict(processes=timing.PROCESSES, results=RESULTS, docs=DOCS)

#: the assembly rules of the speed table (bench_assembly.py)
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

#: name: (degree, nonlocal model or None, quadrature strategy, mesh sizes h)
METHODS = {
    "local P1": (1, None, None, (0.1, 0.08, 0.064, 0.05, 0.04, 0.032)),
    "local P2": (2, None, None, (0.16, 0.12, 0.09, 0.07, 0.055)),
    "nonlocal P1 plain": (1, "plain", "rays", (0.1, 0.08, 0.064, 0.05)),
    "nonlocal P1 corrected": (1, "corrected", "rays", (0.1, 0.08, 0.064, 0.05)),
    "nonlocal P1 indicator": (1, "plain", "indicator", (0.1, 0.08, 0.064)),
    "nonlocal P2 plain": (2, "plain", "rays", (0.2, 0.16)),
}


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
    if os.path.exists(JSON):
        with open(JSON) as fh:
            parts += section(json.load(fh))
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


# --------------------------------------------------------------------------- work–precision
def _curve(rows, name):
    rr = sorted((r for r in rows if r["method"] == name), key=lambda r: r["t_total"])
    return np.array([r["t_total"] for r in rr]), np.array([r["err"] for r in rr])


def time_to_reach(rows, name, target):
    """Seconds the method needs for relative error ``target`` (log–log interpolation between
    its sizes); None when no size of it reaches the target."""
    rr = sorted((r for r in rows if r["method"] == name), key=lambda r: r["h"], reverse=True)
    for a, b in zip(rr, rr[1:]):
        if a["err"] >= target >= b["err"] and a["err"] > b["err"]:
            s = np.log(target / a["err"]) / np.log(b["err"] / a["err"])
            return float(np.exp(np.log(a["t_total"]) + s * np.log(b["t_total"] / a["t_total"])))
    return None


def reached_by(rows, name, target):
    """``(seconds, text)``: the time to reach ``target`` and how it prints (``"≤ t"`` when the
    coarsest size already does better, an upper bound); ``(None, "–")`` when no size does."""
    rr = sorted((r for r in rows if r["method"] == name), key=lambda r: r["h"], reverse=True)
    if not rr:
        return None, "–"
    if rr[0]["err"] <= target:
        return rr[0]["t_total"], f"≤ {rr[0]['t_total']:.2f} s"
    t = time_to_reach(rows, name, target)
    return (None, "–") if t is None else (t, f"{t:.2f} s")


TARGETS = (0.2, 0.1, 0.05, 0.02, 0.01, 0.005)


def table(rows):
    L = ["| method | h | δ | tets | dofs | nnz(K) | assembly [s] | solve [s] (its) | total [s] "
         "| peak RSS [MiB] | L² error |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    for name in METHODS:
        for r in sorted((r for r in rows if r["method"] == name), key=lambda r: -r["h"]):
            d = "–" if r["delta"] is None else f"{r['delta']:.3g}"
            L.append(f"| {name} | {r['h']:g} | {d} | {r['tets']:,} | {r['dofs']:,} | "
                     f"{r['nnz']:,} | {r['t_asm']:.2f} | {r['t_solve']:.2f} ({r['iterations']}) "
                     f"| {r['t_total']:.2f} | {r['peak_mib']:.0f} | {r['err']:.3e} |")
    return "\n".join(L)


def rate(rows, name):
    """The convergence rate in the element size: least-squares slope of log(error) against
    log(n^(−1/3)), n the elements inside B (Gmsh's curvature rule refines near the sphere, so
    the nominal h overstates the coarse sizes); None with fewer than 3 sizes (two nearby
    meshes give a slope that is mostly noise)."""
    rr = [r for r in rows if r["method"] == name]
    if len(rr) < 3 or any("tets_body" not in r for r in rr):
        return None
    x = -np.log([r["tets_body"] for r in rr]) / 3.0
    return float(np.polyfit(x, np.log([r["err"] for r in rr]), 1)[0])


def reach_table(rows):
    L = ["| method | rate in h | " + " | ".join(f"error {t:g}" for t in TARGETS) + " |",
         "|---|---|" + "---|" * len(TARGETS)]
    best = {}
    for t in TARGETS:
        vals = {n: reached_by(rows, n, t)[0] for n in METHODS}
        ok = {n: v for n, v in vals.items() if v is not None}
        best[t] = min(ok, key=ok.get) if ok else None
    for name in METHODS:
        cells = []
        for t in TARGETS:
            s = reached_by(rows, name, t)[1]
            cells.append(f"**{s}**" if best[t] == name else s)
        q = rate(rows, name)
        L.append(f"| {name} | {'–' if q is None else f'{q:.2f}'} | " + " | ".join(cells) + " |")
    return "\n".join(L), best


def section(res) -> list:
    """The docs/performance.md section (lines) from the saved results."""
    rows = res["rows"]
    rt, best = reach_table(rows)
    said = []
    for t in TARGETS:
        if best[t]:
            said.append(f"{t:g}: {best[t]}")
    first = ("A sphere of radius ρ = 0.25 (E = 10) in a matrix (E = 1), ν = 0.3, in the body "
             "B = [−0.4, 0.4]³, with the exact local solution (radial, hydrostatic far field "
             "u → x; `corrected_study.radial_solution`) prescribed on ∂B for the local "
             "methods (Gmsh mesh of B) and on a 2δ volume-constraint layer around B for the "
             "nonlocal ones (Gmsh mesh of B padded by 2δ, every dof outside B prescribed). "
             "Error: relative L² error against the exact solution on the elements inside B. "
             "Time: assembly (for the corrected model including its interface geometry and "
             "local matrix) plus `nlfem.solve.solve` (`method=\"auto\"`; AMG-GMRES for the "
             "non-symmetric corrected matrix; tolerance 1e-8), 2 threads.")
    return ["## Work against precision", "",
            f"*{res['machine']}, {res['date']}, `{res['command']}`.*", "",
            first + " δ = 2h for every nonlocal method; P1 nonlocal rules as in the speed "
            "table (`rays`: the default, `indicator`: the crude rule), P2 the P2 default rule. "
            "Assembly and solve are timed once per size, one fresh process per method (sizes "
            "in increasing order, the smallest run twice and the second run kept); meshing is "
            "not counted. Peak RSS: the process's high-water mark after the size.", "",
            "![work against precision](img/work_precision.png)", "",
            "Rate: the least-squares slope of log error against log n^(−1/3), n the elements "
            "inside B (Gmsh refines near the sphere by curvature, so the nominal h overstates "
            "the coarse sizes); \"–\" with fewer than 3 sizes (nonlocal P2: two, each "
            "about 140 s and 8 GiB on this machine). "
            "Time to reach a relative error (log–log interpolation between a method's sizes; "
            "\"≤\": its coarsest size already does better; bold: the fastest; \"–\": no size "
            "reached it):", "", rt, "",
            "Fastest to each error: " + "; ".join(said) + ".", "",
            table(rows), ""]
