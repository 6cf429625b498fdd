"""Where the time of one assembly goes: phase timings, writes per nonzero, dilatation rate.

Usage::

    python benchmarks/profile_assembly.py                # 16³ cells, δ = 2h and 3h, 2 threads
    python benchmarks/profile_assembly.py 16 2 2         # N, δ/h, threads
    python benchmarks/profile_assembly.py 8 2 2 --json   # also the result as JSON (last line)

Times (wall, after a JIT warm-up on a tiny mesh, best of 2 assemblies per case; the
local scikit-fem assembly warm, minimum of 3 after one discarded call: the rule of
``benchmarks/timing.py``) the phases of :func:`nlfem.assemble` by wrapping the functions
that implement them: pass 1 (``reach``: the horizon search), the block pattern, pass 2
(the ray kernels on the threads, ``run_partitioned``; ``assemble_rays`` is also summed
over the threads), the merge of the workers' private rows, the y–y scatter and the CSR
finish, for λ = 1.5 (with the dilatation form) and λ = μ = 1 (shear only).  Next to them:
the scattered additions into K (:func:`nlfem.core.assembly.write_counts`) per nonzero and
the rate of the dilatation part — its additions over the pass-2 time it adds (pass 2 with
the dilatation less pass 2 shear only), and over the whole-assembly time it adds.
``bench_assembly.py profile`` runs this in fresh processes for the docs.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import timing  # noqa: E402

LAM, MU = 1.5, 1.0

#: (key, label) of the phases, in order; "other" is the total less the phases
PHASES = [("reach", "horizon search (pass 1)"), ("block_pattern", "block pattern"),
          ("pass2", "pass 2: ray kernels on the threads"), ("add_private", "merge private rows"),
          ("scatter_yy", "y–y scatter"), ("csr", "CSR finish"),
          ("other", "other (points, coefficients, buffers)")]


def _wrapped(times):
    """Wrap the phase functions so that each call adds its wall time to ``times``;
    returns a function that undoes the wrapping."""
    from nlfem.core import assembly, kernels
    saved = []

    def wrap(mod, name, key):
        f = getattr(mod, name)
        saved.append((mod, name, f))

        def timed(*a, **k):
            t0 = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                times[key] = times.get(key, 0.0) + time.perf_counter() - t0
        setattr(mod, name, timed)

    wrap(assembly, "reach", "reach")
    wrap(assembly, "block_pattern", "block_pattern")
    wrap(assembly, "run_partitioned", "pass2")
    wrap(kernels, "assemble_rays", "rays_thread_s")
    wrap(kernels, "add_private", "add_private")
    wrap(kernels, "scatter_yy", "scatter_yy")
    wrap(kernels, "blocks_to_csr", "csr")
    wrap(kernels, "csr_structure", "csr")

    def undo():
        for mod, name, f in reversed(saved):
            setattr(mod, name, f)
    return undo


def _one(basis, model, threads, calls):
    """Phase times of the fastest of ``calls`` assemblies, and nnz(K)."""
    import nlfem
    best, nnz = None, 0
    for _ in range(calls):
        times = {}
        undo = _wrapped(times)
        try:
            t0 = time.perf_counter()
            K = nlfem.assemble(basis, model, options=nlfem.Options(threads=threads))
            times["total"] = time.perf_counter() - t0
        finally:
            undo()
        nnz = int(K.nnz)
        del K
        if best is None or times["total"] < best["total"]:
            best = times
    for k, _ in PHASES:
        best.setdefault(k, 0.0)
    best["other"] = best["total"] - sum(best[k] for k, _ in PHASES if k != "other")
    best["nnz"] = nnz
    return best


def profile(N=16, ratio=2.0, threads=2, calls=timing.NONLOCAL_CALLS):
    """The profile of one case as a dict: ``dil`` (λ ≠ μ) and ``shear`` (λ = μ) phase times,
    write counts, writes per nonzero and the dilatation rates."""
    import numpy as np
    import skfem
    import nlfem
    timing.jit_warmup(1, None, threads)
    g = np.linspace(0, 1, N + 1)
    b = skfem.Basis(skfem.MeshTet.init_tensor(g, g, g), skfem.ElementVector(skfem.ElementTetP1()))
    t_local = timing.warm_local(b, LAM, MU).wall
    out = dict(N=N, ratio=ratio, threads=threads, t_local=t_local, load=os.getloadavg()[0])
    for key, lam in (("dil", LAM), ("shear", MU)):
        model = nlfem.LPS(ratio / N, lam, MU)
        ph = _one(b, model, threads, calls)
        c = timing.write_counts(b, model, None, threads)
        ph.update(t_local=t_local, writes=c["total"], writes_dil=c["dilatation"],
                  writes_shear=c["shear"], writes_per_nnz=c["total"] / ph["nnz"])
        out[key] = ph
    d, s = out["dil"], out["shear"]
    extra_pass2 = d["pass2"] - s["pass2"]
    extra_total = d["total"] - s["total"]
    out["dil_pass2_s"], out["dil_total_s"] = extra_pass2, extra_total
    out["dil_rate"] = d["writes_dil"] / extra_pass2 if extra_pass2 > 0 else None
    out["dil_rate_total"] = d["writes_dil"] / extra_total if extra_total > 0 else None
    out["shear_rate"] = s["writes"] / s["pass2"] if s["pass2"] > 0 else None
    return out


def report(r) -> str:
    """The profile as text."""
    d, s = r["dil"], r["shear"]
    L = [f"N={r['N']} δ={r['ratio']:g}h threads={r['threads']}: warm local assembly "
         f"{r['t_local']:.2f} s (load average {r['load']:.1f})",
         f"  {'phase':48s} {'λ=1.5 [s]':>10s} {'λ=μ [s]':>10s}"]
    for k, label in PHASES:
        L.append(f"  {label:48s} {d[k]:10.2f} {s[k]:10.2f}")
    L.append(f"  {'  (assemble_rays, thread-seconds)':48s} {d['rays_thread_s']:10.2f} "
             f"{s['rays_thread_s']:10.2f}")
    L.append(f"  {'total':48s} {d['total']:10.2f} {s['total']:10.2f}")
    L.append(f"  {'ratio to local':48s} {d['total'] / r['t_local']:9.1f}× "
             f"{s['total'] / r['t_local']:9.1f}×")
    L.append(f"  {'nnz(K)':48s} {d['nnz']:10.3g} {s['nnz']:10.3g}")
    L.append(f"  {'additions into K':48s} {d['writes']:10.3g} {s['writes']:10.3g}")
    L.append(f"  {'  of them dilatation':48s} {d['writes_dil']:10.3g} {0:10.3g}")
    L.append(f"  {'writes per nonzero':48s} {d['writes_per_nnz']:10.1f} {s['writes_per_nnz']:10.1f}")
    rate = "–" if r["dil_rate"] is None else f"{r['dil_rate']:.3g}"
    rt = "–" if r["dil_rate_total"] is None else f"{r['dil_rate_total']:.3g}"
    L.append(f"  dilatation: {d['writes_dil']:.3g} additions; pass 2 {r['dil_pass2_s']:.2f} s "
             f"longer than λ = μ → {rate} additions/s; whole assembly {r['dil_total_s']:.2f} s "
             f"longer → {rt} additions/s")
    if r.get("shear_rate"):
        L.append(f"  shear only (λ = μ): {s['writes']:.3g} additions in pass 2's "
                 f"{s['pass2']:.2f} s (with the ray walks) → {r['shear_rate']:.3g} additions/s")
    return "\n".join(L)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("N", nargs="?", type=int, default=16)
    ap.add_argument("ratio", nargs="?", type=float, default=None,
                    help="δ/h (default: 2 and 3)")
    ap.add_argument("threads", nargs="?", type=int, default=2)
    ap.add_argument("--json", action="store_true", help="print the results as JSON (last line)")
    a = ap.parse_args(argv)
    res = []
    for ratio in ([a.ratio] if a.ratio else [2.0, 3.0]):
        r = profile(a.N, ratio, a.threads)
        print(report(r), flush=True)
        res.append(r)
    if a.json:
        print(json.dumps(res if len(res) > 1 else res[0]))


if __name__ == "__main__":
    main()
