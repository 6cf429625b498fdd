"""The specimen of ``nlfem demo`` at three sizes, every nonlocal model against local P1 FE.

The composite of :mod:`nlfem.app.demo` (a stiff sphere of radius 1/3 in the unit cube,
E = 10 in 1, ν = 0.3, the cube on a slab z ∈ [−2δ, 0] held at zero, traction
(0, 0, −0.02) on the top face, the lateral faces free, δ = 1.5 h) at n = 6, 12, 18 cells
per side: plain LPS and every model of :data:`nlfem.app.demo.MODELS`, each as the relative
L² difference to local P1 FE on the same mesh in the cube, in the band |d| < 2δ around Γ
and within 2δ of the free faces; the time of the plain assembly, of each model's forms on
top of it and of each solve (the local assembly warm, by ``benchmarks/timing.py``'s rule);
the measured asymmetry of each matrix.  Then the demo itself
(``nlfem demo``, size medium): its summary (the printed table and the pick line) and its
picture, ``docs/img/demo.png``.

    python benchmarks/demo_study.py             # measure: benchmarks/demo_study.json (≈ 3 min)
    python benchmarks/demo_study.py --write     # measure, then write the docs
    python benchmarks/demo_study.py --write-only   # the docs from the stored JSON
    python benchmarks/demo_study.py --demo-only --write   # the demo again (≈ 20 s), rows kept

``--write`` puts the table into ``docs/choosing.md`` (between ``<!-- demo_study:begin -->``
and ``<!-- demo_study:end -->``) and the demo's printed table into ``README.md`` and
``docs/choosing.md`` (``<!-- demo_output:begin -->`` … ``end``), by
:func:`benchmarks.docblock.write`.  Timing: one process, 2 threads unless
``NLFEM_NUM_THREADS`` says otherwise, one call each, after a warm-up pass at the smallest
size (numba compiles or loads its cache there); the plain assembly is shared by every model
(``nlfem.core.assembly.add_models``).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import docblock  # noqa: E402
import timing  # noqa: E402

JSON = HERE / "demo_study.json"
CHOOSING = ROOT / "docs" / "choosing.md"
README = ROOT / "README.md"
FIGURE = ROOT / "docs" / "img" / "demo.png"
SIZES = (6, 12, 18)
BEGIN, END = "<!-- demo_study:begin -->", "<!-- demo_study:end -->"
OUT_BEGIN, OUT_END = "<!-- demo_output:begin -->", "<!-- demo_output:end -->"


def asymmetry(A) -> float:
    """``max |A − Aᵀ| / max |A|``."""
    d = abs(A - A.T)
    return float(d.max() / abs(A).max()) if d.nnz else 0.0


def best_of(fn, calls: int = timing.NONLOCAL_CALLS, once_above: float = 30.0):
    """``timing.best_of``, but one call when the first takes longer than ``once_above`` s."""
    first = timing.measure(fn, 1)
    if first.wall > once_above or calls <= 1:
        return first
    again = timing.measure(fn, calls - 1)
    return again if again.wall < first.wall else first


#: the models a run computes (``--models``; default all): the stored rows of the others kept
SELECTED: list = []


def measure_size(n: int, threads=None) -> list:
    """Every model on the demo specimen at ``n``: one row per model (local P1 first)."""
    import numpy as np

    from nlfem.app import demo
    from nlfem.core.assembly import assemble
    from nlfem.core.options import Options
    from nlfem.fe import local_stiffness

    t = time.perf_counter()
    sp = demo.specimen(n)
    t_mesh = time.perf_counter() - t
    common = dict(n=n, h=sp.h, delta=sp.delta, tets=int(sp.mesh.t.shape[1]),
                  dofs=int(sp.basis.N), free=int(sp.basis.N - sp.D.size),
                  curvature_radius=float(sp.gamma.curvature_radius()),
                  region_elements={k: int(v.size) for k, v in sp.regions.items()},
                  t_mesh=t_mesh)
    warm = timing.warm_local(sp.basis, sp.lam, sp.mu,
                             assemble=lambda b: local_stiffness(b, sp.lam, sp.mu))
    K_loc, t_loc = warm.value, warm.wall
    u_loc, info = demo.solve_model(sp, K_loc, True, local=True)
    rows = [dict(common, model="local", label=demo.LOCAL_LABEL, t_assembly=t_loc,
                 t_solve=info["time"], solver="direct", iterations=0, asymmetry=0.0,
                 nnz=int(K_loc.nnz), differences={k: 0.0 for k in demo.REGIONS})]
    best = best_of(lambda: assemble(sp.basis, sp.model, options=Options(threads=threads)))
    K, t_plain = best.value, best.wall
    for name in ("plain", *demo.MODELS):
        if SELECTED and name not in SELECTED:
            continue
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            best = best_of(lambda: demo.nonlocal_matrix(sp, name, K, threads=threads))
            (A, symmetric), t_forms = best.value, best.wall
        u, info = demo.solve_model(sp, A, symmetric)
        rows.append(dict(common, model=name,
                         label=demo.PLAIN_LABEL if name == "plain" else demo.MODELS[name][0],
                         t_plain=t_plain, t_forms=0.0 if name == "plain" else t_forms,
                         t_local=t_loc, t_solve=info["time"], solver=info["method"],
                         iterations=int(info.get("iterations") or 0),
                         asymmetry=asymmetry(A), nnz=int(A.nnz),
                         differences=demo.differences(sp, u, u_loc),
                         warnings=sorted({" ".join(str(w.message).split()) for w in caught})))
        print(n, name, rows[-1]["differences"], f"{t_forms:.1f} s", flush=True)
        del A
    return rows


#: how the times of a study were taken (stored with the study; the first stored study
#: predates the field)
TIMING = (f"one process, after a warm-up pass at the smallest size; each nonlocal step the "
          f"best of {timing.NONLOCAL_CALLS} calls (one above 30 s), the local assembly warm: "
          f"one call discarded, then the minimum of {timing.LOCAL_CALLS}; the machine is "
          f"shared, so the times are indicative")
TIMING_V1 = (f"one process; each nonlocal step one call after a warm-up at the smallest size, "
             f"the local assembly warm: one call discarded, then the minimum of "
             f"{timing.LOCAL_CALLS}")


def measure_demo(threads=None) -> dict:
    """``nlfem demo`` (size medium) once: its summary; its picture into docs/img/demo.png."""
    from nlfem.app.demo import run_demo

    tmp = Path(tempfile.mkdtemp(prefix="nlfem-demo-study-"))
    res = run_demo("medium", out=tmp, progress=False, threads=threads)
    FIGURE.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(tmp / "nlfem-demo.png", FIGURE)
    shutil.rmtree(tmp, ignore_errors=True)
    return dict(res.summary, load=os.getloadavg()[0])


def measure(sizes=SIZES, threads=None) -> dict:
    """The study (a warm-up pass at the smallest size first) and the demo's summary."""
    import platform

    t0 = time.perf_counter()
    load = os.getloadavg()[0]
    measure_size(sizes[0], threads)                     # warm-up: JIT compile or cache load
    rows = [r for n in sizes for r in measure_size(n, threads)]
    summary = measure_demo(threads)
    return {"command": "python benchmarks/demo_study.py", "machine": docblock.machine(),
            "date": time.strftime("%Y-%m-%d %H:%M"), "load": load,
            "threads": threads or int(os.environ.get("NLFEM_NUM_THREADS", 0)) or os.cpu_count(),
            "python": platform.python_version(), "seconds": time.perf_counter() - t0,
            "load_end": os.getloadavg()[0], "timing": TIMING, "rows": rows, "demo": summary}


# --------------------------------------------------------------------------- rendering
def _pct(x: float) -> str:
    return f"{100 * x:.2f} %"


def rows_of(data: dict, n: int) -> dict:
    """``{model: row}`` at size ``n``."""
    return {r["model"]: r for r in data["rows"] if r["n"] == n}


def table(data: dict) -> str:
    """The study table (Markdown) from the stored JSON."""
    out = [f"*Generated by `python benchmarks/demo_study.py --write` on {data['machine']}, "
           f"{data['date']} (load average {data['load']:.1f} at the start"
           + (f", {data['load_end']:.1f} at the end" if "load_end" in data else "") +
           f"; {data['threads']} threads; {data.get('timing', TIMING_V1)}).*", "",
           "The specimen of `nlfem demo` (a stiff sphere of radius 1/3 in the unit cube, "
           "E = 10 in 1, ν = 0.3, on a slab z ∈ [−2δ, 0] held at zero, traction (0, 0, −0.02) "
           "on the top face, the lateral faces free, δ = 1.5 h). Relative L² difference to local "
           "P1 FE on the same mesh in the cube, in the band |d| < 2δ around Γ and within 2δ of "
           "the free faces (elements by centroid). `forms`: seconds of the model's forms on "
           "top of the plain assembly (`+%`: relative to it); `asymmetry`: "
           "max |K − Kᵀ| / max |K|; `solver`: AMG-preconditioned CG or GMRES to 1e-10 "
           "(iterations).", "",
           "| n | h | δ | dofs | model | cube | near Γ | near free faces | assembly [s] | "
           "forms [s] (+%) | solve [s] | solver | asymmetry |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in data["rows"]:
        d = r["differences"]
        if r["model"] == "local":
            asm, forms = f"{r['t_assembly']:.2f}", "–"
        else:
            asm = f"{r['t_plain']:.2f}"
            forms = "–" if r["model"] == "plain" else \
                f"{r['t_forms']:.2f} (+{100 * r['t_forms'] / r['t_plain']:.0f} %)"
        out.append(f"| {r['n']} | {r['h']:.4g} | {r['delta']:.4g} | {r['dofs']} | {r['label']} | "
                   f"{_pct(d['body'])} | {_pct(d['band'])} | {_pct(d['faces'])} | {asm} | "
                   f"{forms} | {r['t_solve']:.2f} | {r['solver']} {r['iterations']} | "
                   f"{r['asymmetry']:.1e} |")
    out += ["", "Read from the rows above:", ""] + findings(data)
    warned = sorted({(r["n"], w) for r in data["rows"] for w in r.get("warnings", [])})
    if warned:
        out += ["", "Warnings raised while building the models:", ""]
        out += [f"* n = {n}: {w}" for n, w in warned]
    return "\n".join(out)


def findings(data: dict) -> list:
    """Sentences computed from the rows: the recommended model against plain LPS and
    against the corrected surface model, per size."""
    out = []
    for n in sorted({r["n"] for r in data["rows"]}):
        m = rows_of(data, n)
        if not {"plain", "recommended", "corrected"} <= set(m):
            continue
        rec, pl, co = (m[k]["differences"] for k in ("recommended", "plain", "corrected"))
        closer = [k for k in rec if rec[k] < pl[k]]
        sym_first = [k for k in rec if rec[k] < co[k]]
        where = ("in every region" if len(sym_first) == len(rec) else
                 "in no region" if not sym_first else "only " + ", ".join(sym_first))
        ratio = pl["body"] / rec["body"]
        head = (f"{ratio:.1f}× closer to local FE than plain LPS in the cube" if ratio > 1 else
                f"farther from local FE than plain LPS in the cube ({_pct(rec['body'])} against "
                f"{_pct(pl['body'])})")
        every = ("closer in every region" if len(closer) == len(rec) else
                 "closer in no region" if not closer else "closer only " + ", ".join(closer))
        out.append(f"* n = {n}: the recommended model is {head} ({every}); the symmetric "
                   f"surface model under the corrected interface is closer to local FE than the "
                   f"corrected surface model {where}.")
    return out


def block(data: dict) -> str:
    return f"{BEGIN}\n{table(data)}\n{END}\n\n"


def output_block(data: dict) -> str:
    """The demo's printed comparison (timings as measured) in a text block."""
    s = data["demo"]
    return (f"{OUT_BEGIN}\n<!-- generated by benchmarks/demo_study.py --write; edit the script, "
            f"not this block -->\n```text\n$ nlfem demo\n{s['table']}\n{s['pick']}\n"
            f"wrote nlfem-demo.png\nwrote nlfem-demo.vtu\nwrote nlfem-demo.json\n```\n{OUT_END}\n\n")


def write_docs(data: dict) -> None:
    docblock.write(CHOOSING, BEGIN, END, block(data), "The demo's specimen at three sizes")
    for doc in (README, CHOOSING):
        docblock.write(doc, OUT_BEGIN, OUT_END, output_block(data), "What `nlfem demo` prints")


def rendered(data: dict | None = None) -> dict:
    """``{(path, begin, end): block}`` of every block this script writes (for the tests)."""
    data = data if data is not None else json.loads(JSON.read_text())
    return {(CHOOSING, BEGIN, END): block(data),
            (README, OUT_BEGIN, OUT_END): output_block(data),
            (CHOOSING, OUT_BEGIN, OUT_END): output_block(data)}


def demo_models() -> list:
    from nlfem.app import demo

    return list(demo.MODELS)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--write", action="store_true", help="measure, then write the docs")
    ap.add_argument("--write-only", action="store_true", help="the docs from the stored JSON")
    ap.add_argument("--demo-only", action="store_true",
                    help="rerun only the demo (its printout and picture), keep the stored rows")
    ap.add_argument("--sizes", type=int, nargs="+", default=list(SIZES))
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--models", nargs="+", default=None,
                    help="measure only these models (and plain LPS and local FE); the stored "
                         "rows of the others are kept, the demo's summary too")
    args = ap.parse_args(argv)
    if args.models:
        SELECTED[:] = ["plain", *args.models]
        old = json.loads(JSON.read_text())
        rows = [r for n in args.sizes for r in measure_size(n, args.threads)]
        new = {(r["n"], r["model"]) for r in rows}
        old["rows"] = sorted([r for r in old["rows"] if (r["n"], r["model"]) not in new] + rows,
                             key=lambda r: (r["n"], ["local", "plain", *demo_models()].index(
                                 r["model"]) if r["model"] in ["local", "plain",
                                                               *demo_models()] else 99))
        JSON.write_text(json.dumps(old, indent=1, default=float) + "\n")
        print(table(old))
        if args.write:
            write_docs(old)
        return
    if args.write_only:
        data = json.loads(JSON.read_text())
    elif args.demo_only:
        data = json.loads(JSON.read_text())
        data["demo"] = measure_demo(args.threads)
        JSON.write_text(json.dumps(data, indent=1, default=float) + "\n")
    else:
        data = measure(tuple(args.sizes), args.threads)
        JSON.write_text(json.dumps(data, indent=1, default=float) + "\n")
        print(table(data))
    if args.write or args.write_only:
        write_docs(data)


if __name__ == "__main__":
    main()
