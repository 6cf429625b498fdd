"""Distributed assembly and solve (nlfem.distributed, PETSc): 1 and 2 MPI ranks.

Usage::

    python benchmarks/bench_distributed.py                 # 12³ and 16³, print the tables
    python benchmarks/bench_distributed.py --sizes 12 16 24
    python benchmarks/bench_distributed.py --write         # also write docs/distributed.md
    python benchmarks/bench_distributed.py --composite --write   # only the coupled composite

Each configuration runs in a fresh ``mpiexec -n R`` launch (JIT cached by a warm-up
run first); a serial ``nlfem.assemble`` + ``nlfem.solve.solve(method="cg")`` of the
same problem runs in its own fresh process as the baseline.  Problem: the unit cube,
``MeshTet.init_tensor`` with N cells per side, P1, λ = 1.5, μ = 1 (the setup of
bench_assembly.py), δ = 2h (h = 1/N), the dofs within δ of the boundary prescribed
(zero), body force (1, 1, 1); CG + GAMG with the rigid-body near-null space to
``‖r‖/‖f‖ ≤ 1e-8``.  A second table: GAMG-CG iterations on 2 ranks for
ν ∈ {0, 0.25, 0.45} (E = 1).

``--composite``: the per-rank table of a coupled composite on 2 ranks (the scene of
tutorial 6, a stiff sphere in a cube meshed by the ``sphere_inclusion`` generator, with
``variant = "corrected"`` and ``region = { near_interface = "2delta" }``), next to the
serial run of the same scene; it is stored under ``"composite"`` in the JSON, the other
tables are kept from it.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import timing  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "distributed.md"
RAW = ROOT / "benchmarks" / "bench_distributed.json"
TOL = 1e-8


def problem(n, nu=None):
    import numpy as np
    import skfem

    import nlfem
    from nlfem.loads import body_force, layer_dofs

    g = np.linspace(0.0, 1.0, n + 1)
    mesh = skfem.MeshTet.init_tensor(g, g, g)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    lam, mu = (1.5, 1.0) if nu is None else nlfem.lame_from_young(1.0, nu)
    delta = 2.0 / n
    model = nlfem.LPS(delta, lam, mu)
    D = layer_dofs(basis, delta)
    f = np.asarray(body_force(basis, lambda x: np.ones_like(x)))
    return basis, model, D, f


def single_mpi(n, nu, out):
    """One distributed assembly + solve; rank 0 writes every rank's figures to ``out``."""
    import nlfem.distributed as nd
    from petsc4py import PETSc

    comm = PETSc.COMM_WORLD
    basis, model, D, f = problem(n, nu)
    # the best of timing.NONLOCAL_CALLS assemblies (benchmarks/timing.py), as the serial
    # baseline; the previous matrix is destroyed on every rank before the next call
    times, dA = [], None
    for _ in range(timing.NONLOCAL_CALLS):
        if dA is not None:
            dA.mat.destroy()
            dA = None
        comm.barrier()
        t0 = time.perf_counter()
        dA = nd.assemble(basis, model)
        comm.barrier()
        times.append(time.perf_counter() - t0)
    t_asm = min(times)
    t0 = time.perf_counter()
    u, info = nd.solve(dA, f, D=D, tol=TOL)
    t_solve = time.perf_counter() - t0
    nnz = int(dA.mat.getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)["nz_used"])
    st = dict(dA.stats, peak_mib=nd.peak_memory_mib())
    allst = comm.tompi4py().gather(st, root=0)
    if comm.getRank() == 0:
        Path(out).write_text(json.dumps({
            "N": n, "nu": nu, "ranks": comm.getSize(), "ndofs": int(basis.N), "nnz": nnz,
            "nelems": int(basis.mesh.t.shape[1]), "t_asm": t_asm, "t_solve": t_solve,
            "iterations": info["iterations"], "residual": info["residual"],
            "per_rank": allst}))


def single_serial(n, out):
    import nlfem
    from nlfem.distributed.assembly import peak_memory_mib
    from nlfem.solve import solve

    basis, model, D, f = problem(n)
    timing.jit_warmup(1)
    tk = timing.best_of(lambda: nlfem.assemble(basis, model))    # benchmarks/timing.py
    K, t_asm, cpu = tk.value, tk.wall, tk.cpu
    del tk
    t0 = time.perf_counter()
    _, info = solve(K, f, D=D, method="cg", tol=TOL, basis=basis)
    t_solve = time.perf_counter() - t0
    Path(out).write_text(json.dumps({"N": n, "ranks": 0, "nnz": int(K.nnz), "t_asm": t_asm,
                                     "cpu_assemble": cpu,
                                     "t_solve": t_solve, "iterations": info["iterations"],
                                     "peak_mib": peak_memory_mib()}))


#: the coupled composite: the particle composite of examples/ (Gmsh ``inclusions`` generator,
#: corrected rows, nonlocal within 2δ of the spheres); seed 2: with the example's seed 1 one
#: nonlocal row of the current mesh reaches the constraint layer (the region check refuses it)
COMPOSITE_SCENE = "examples/composite_inclusions.toml"
COMPOSITE_SETS = ("mesh.seed=2",)


def composite_problem(scene_path, overrides, comm=None):
    """``(scene, problem, region)`` of the composite; the mesh built once (rank 0 under MPI)."""
    from nlfem.app.problem import build_mesh, coupling_region, set_up
    from nlfem.app.progress import Progress
    from nlfem.app.scene import load_scene

    scene = load_scene(ROOT / scene_path, list(overrides))
    if comm is None:
        mesh = build_mesh(scene)
    else:
        mcomm = comm.tompi4py()
        mesh = mcomm.bcast(build_mesh(scene) if mcomm.rank == 0 else None, root=0)
    pb = set_up(scene, mesh, Progress(False))
    return scene, pb, coupling_region(scene, mesh, pb.delta, pb.D)


def composite_mpi(spec, out):
    """The composite on the ranks of COMM_WORLD: best of 2 assemblies, one solve; rank 0 writes."""
    import numpy as np

    import nlfem.distributed as nd
    from petsc4py import PETSc

    comm = PETSc.COMM_WORLD
    t0 = time.perf_counter()
    scene, pb, region = composite_problem(*spec, comm=comm)
    t_setup = time.perf_counter() - t0
    times, cpus, dA = [], [], None
    for _ in range(timing.NONLOCAL_CALLS):
        if dA is not None:
            dA.mat.destroy()
            dA = None
        comm.barrier()
        t0, c0 = time.perf_counter(), time.process_time()
        dA = nd.assemble(pb.basis, pb.model, comm=comm, region=region, **pb.options)
        cpus.append(time.process_time() - c0)
        comm.barrier()
        times.append(time.perf_counter() - t0)
    peak_asm = nd.peak_memory_mib()
    t0 = time.perf_counter()
    u, info = nd.solve(dA, pb.f_nl, D=pb.D, x=pb.x, tol=TOL)
    t_solve = time.perf_counter() - t0
    nnz = int(dA.mat.getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)["nz_used"])
    best = int(np.argmin(times))
    st = dict(dA.stats, t_solve=t_solve, peak_asm_mib=peak_asm, peak_mib=nd.peak_memory_mib(),
              cpu_total=cpus[best])
    allst = comm.tompi4py().gather(st, root=0)
    if comm.getRank() == 0:
        Path(out).write_text(json.dumps({
            "ranks": comm.getSize(), "ndofs": int(pb.basis.N), "nnz": nnz,
            "nelems": int(pb.basis.mesh.t.shape[1]), "t_setup": t_setup, "t_asm": min(times),
            "t_asm_calls": times, "t_solve": t_solve, "iterations": info["iterations"],
            "method": info["method"], "residual": info["residual"], "u": u.tolist(),
            "per_rank": allst}))


def composite_serial(spec, out):
    """The composite serially: best of 2 ``nlfem.assemble(region=...)``, one direct solve,
    and what a split of the rows (instead of the elements) would make each rank assemble."""
    import numpy as np

    import nlfem
    from nlfem.core.dofs import scalar_dofs
    from nlfem.core.quadrature import outer_points
    from nlfem.coupling import outer_elements_for, plan
    from nlfem.distributed.assembly import peak_memory_mib
    from nlfem.distributed.partition import layout, rcb_partition
    from nlfem.interface.corrected import corrected_nodes
    from nlfem.solve import solve

    scene, pb, region = composite_problem(*spec)
    basis, model = pb.basis, pb.model
    timing.jit_warmup(1)
    tk = timing.best_of(lambda: nlfem.assemble(basis, model, region=region, **pb.options))
    K = tk.value
    peak_asm = peak_memory_mib()
    t0 = time.perf_counter()
    u, info = solve(K, pb.f_nl, D=pb.D, x=pb.x, method="direct", symmetric=False)
    t_solve = time.perf_counter() - t0
    pl = plan(basis, model, region)
    mesh = basis.mesh
    iface = pb.options.get("interface")
    rebuilt = 0 if iface is None or iface.variant != "corrected" else np.intersect1d(
        corrected_nodes(mesh, iface.geometry, model.horizon), pl.nonlocal_rows).size
    lay = layout(basis, rcb_partition(mesh, 2), 2)
    edofs = scalar_dofs(basis)
    X = outer_points(mesh, 2)[0]
    row_split = []
    for r in range(2):
        rows = np.zeros(basis.N // 3, dtype=bool)
        rows[pl.nonlocal_rows] = True
        rows &= lay.owner == r
        support = rows[edofs].any(axis=1)
        row_split.append(int(outer_elements_for(mesh, support, model.horizon, X).size))
    Path(out).write_text(json.dumps({
        "ranks": 0, "ndofs": int(basis.N), "nnz": int(K.nnz), "nelems": int(mesh.t.shape[1]),
        "t_asm": tk.wall, "cpu_assemble": tk.cpu, "t_solve": t_solve,
        "outer_elements": int(pl.outer_elements.size), "share": pl.share,
        "outer_share": pl.outer_share, "nonlocal_rows": 3 * int(pl.nonlocal_rows.size),
        "row_split_outer": row_split, "replaced_rows": 3 * int(rebuilt),
        "u": np.asarray(u).tolist(), "peak_asm_mib": peak_asm, "peak_mib": peak_memory_mib()}))


def launch(args, ranks, tmp):
    composite = args[0] == "composite"
    out = Path(tmp) / (f"composite_r{ranks}.json" if composite else
                       f"r{ranks}_{'_'.join(map(str, args))}.json")
    env = dict(os.environ, OMP_NUM_THREADS="1")
    if composite:
        flag = "--composite-serial" if ranks == 0 else "--composite-mpi"
        cmd = [sys.executable, __file__, flag, json.dumps(args[1:]), str(out)]
        if ranks:
            env["NLFEM_NUM_THREADS"] = "1"
            cmd = [shutil.which("mpiexec"), "-n", str(ranks), "--allow-run-as-root",
                   "--oversubscribe"] + cmd
    elif ranks == 0:
        cmd = [sys.executable, __file__, "--serial", str(args[0]), str(out)]
    else:
        env["NLFEM_NUM_THREADS"] = "1"   # one thread per rank: the ranks are the parallelism
        cmd = [shutil.which("mpiexec"), "-n", str(ranks), "--allow-run-as-root", "--oversubscribe",
               sys.executable, __file__, "--mpi", *map(str, args), str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
    return json.loads(out.read_text())


def rcb_boxes(P):
    """The boxes ``(lo, hi)`` that recursive coordinate bisection gives the unit cube (P = 2^k)."""
    import numpy as np

    boxes = [(np.zeros(3), np.ones(3))]
    while len(boxes) < P:
        new = []
        for lo, hi in boxes:
            ax = int(np.argmax(hi - lo))
            mid = 0.5 * (lo[ax] + hi[ax])
            h1, l2 = hi.copy(), lo.copy()
            h1[ax], l2[ax] = mid, mid
            new += [(lo, h1), (l2, hi)]
        boxes = new
    return boxes


def model_prediction(P, w):
    """Mean halo / owned volume of the RCB boxes of the unit cube grown by ``w`` inside it."""
    import numpy as np

    fr = []
    for lo, hi in rcb_boxes(P):
        glo, ghi = np.maximum(lo - w, 0.0), np.minimum(hi + w, 1.0)
        fr.append(np.prod(ghi - glo) / np.prod(hi - lo) - 1.0)
    return float(np.mean(fr))


def tables(rows, nus):
    lines = ["| N³ cells | dofs | nnz(K) | ranks | assembly [s] | kernel CPU per rank [s] | "
             "solve [s] | CG iters | peak RSS per rank [MiB] | entries added per rank | "
             "halo / owned elements (measured) | predicted | off-rank share of the added "
             "entries |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["ranks"] == 0:
            lines.append(f"| {r['N']} | – | {r['nnz']:,} | serial | {r['t_asm']:.2f} | "
                         f"{r['cpu_assemble']:.1f} | {r['t_solve']:.2f} | {r['iterations']} | "
                         f"{r['peak_mib']:.0f} "
                         "| – | – | – | – |")
            continue
        pr = r["per_rank"]
        mem = " / ".join(f"{s['peak_mib']:.0f}" for s in pr)
        halo = " / ".join(f"{s['halo_fraction']:.2f}" for s in pr)
        off = sum(s["offrank_nnz"] for s in pr) / sum(s["local_nnz"] for s in pr)
        cpu = " / ".join(f"{s['cpu_assemble']:.1f}" for s in pr)
        added = " / ".join(f"{s['local_nnz']:,}" for s in pr)
        lines.append(f"| {r['N']} | {r['ndofs']:,} | {r['nnz']:,} | {r['ranks']} | "
                     f"{r['t_asm']:.2f} | {cpu} | {r['t_solve']:.2f} | {r['iterations']} | "
                     f"{mem} | {added} | {halo} | {r['predicted']:.2f} | {off:.3f} |")
    nu_lines = ["| ν | λ | μ | GAMG-CG iterations (2 ranks) | relative residual |",
                "|---|---|---|---|---|"]
    for r in nus:
        import nlfem

        lam, mu = nlfem.lame_from_young(1.0, r["nu"])
        nu_lines.append(f"| {r['nu']} | {lam:.4g} | {mu:.4g} | {r['iterations']} | "
                        f"{r['residual']:.2e} |")
    return "\n".join(lines), "\n".join(nu_lines)


def scene_description(scene_path, overrides) -> str:
    """The composite in words, from its scene: mesh generator and fields, materials, model."""
    from nlfem.app.scene import load_scene, scene_to_dict

    d = scene_to_dict(load_scene(ROOT / scene_path, list(overrides)))
    mesh = ", ".join(f"{k} = {v}" for k, v in d["mesh"].items()
                     if k not in ("generator", "names", "element") and v is not None)
    mats = ", ".join(f"{k}: λ = {v['lam']:.3g}, μ = {v['mu']:.3g}" for k, v in d["materials"].items())
    hz = d["horizon"]
    horizon = (f"δ = {hz['delta']:g}" if hz.get("delta") is not None else
               f"δ = {hz['delta_over_h']:g} h")
    model = ", ".join(f"{k} = {v}" for k, v in d["model"].items() if v not in (None, "none"))
    cons = d["constraints"]
    loads = "; ".join(f"traction {t['value']} on {', '.join(t['on'])}" for t in
                      d["load"].get("traction", []))
    return (f"generator `{d['mesh']['generator']}` with {mesh}; {mats}; {horizon}; {model}; "
            f"prescribed: a layer of {cons['layer']:g} δ on {', '.join(cons['where'])}"
            + (f"; {loads}" if loads else ""))


def composite_table(c):
    """Per-rank table of the coupled composite (``c``: the stored ``"composite"`` entry)."""
    ser, mpi = c["serial"], c["mpi"]
    lines = ["| run | rows owned | nonlocal rows | rows rebuilt (corrected) | nnz stored | "
             "outer elements assembled | outer elements a row split would need | "
             "local-stiffness elements | assembly [s] | of which halo & plan / kernels / "
             "local rows / rebuilt rows / insertion [s] | assembly CPU [s] | kernel CPU [s] | "
             "solve [s] | peak RSS after assembly / solve [MiB] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    lines.append(f"| serial | {ser['ndofs']:,} | {ser['nonlocal_rows']:,} | "
                 f"{ser['replaced_rows']:,} | {ser['nnz']:,} | "
                 f"{ser['outer_elements']:,} | – | {ser['nelems']:,} | {ser['t_asm']:.1f} | – | "
                 f"{ser['cpu_assemble']:.1f} | – | {ser['t_solve']:.1f} (direct) | "
                 f"{ser['peak_asm_mib']:.0f} / {ser['peak_mib']:.0f} |")
    for s, need in zip(mpi["per_rank"], ser["row_split_outer"]):
        parts = [s["t_halo"], s["t_assemble"], s["t_local"], s["t_interface"], s["t_insert"]]
        lines.append(f"| rank {s['rank']} | {s['rows']:,} | {s['nonlocal_rows']:,} | "
                     f"{s['replaced_rows']:,} | {s['nnz']:,} | {s['outer_elements']:,} | "
                     f"{need:,} | {s['local_elements']:,} | {sum(parts):.1f} | "
                     f"{' / '.join(f'{t:.1f}' for t in parts)} | {s['cpu_total']:.1f} | "
                     f"{s['cpu_assemble']:.1f} | {s['t_solve']:.1f} | "
                     f"{s['peak_asm_mib']:.0f} / {s['peak_mib']:.0f} |")
    return "\n".join(lines)


def composite_text(c):
    """The set-up and summary sentences of the composite section (generated)."""
    ser, mpi = c["serial"], c["mpi"]
    pr = mpi["per_rank"]
    return {
        "setup": (f"`{c['scene']}`"
                  + (f" with `{' '.join('--set ' + o for o in c['overrides'])}`"
                     if c["overrides"] else "")
                  + f" ({c['description']}): {ser['nelems']:,} tetrahedra, {ser['ndofs']:,} dofs, "
                  f"{100 * ser['share']:.0f} % of the elements nonlocal, "
                  f"{100 * ser['outer_share']:.0f} % assembled nonlocally. 2 ranks, one "
                  "thread each; the serial run uses the default threads (2)."),
        "summary": (f"The ranks together assembled {sum(s['outer_elements'] for s in pr):,} outer "
                    f"elements, the serial run {ser['outer_elements']:,}: each needed outer "
                    "element once, on the rank that owns it. Had each rank assembled all the "
                    "outer elements its own rows need (a split of the rows), it would have "
                    f"assembled {' and '.join(f'{n:,}' for n in ser['row_split_outer'])}. "
                    f"Gathered nnz {mpi['nnz']:,} (serial {ser['nnz']:,}); "
                    f"{mpi['method']} to ‖r‖/‖f‖ = {mpi['residual']:.1e} in "
                    f"{mpi['iterations']} iterations (tolerance {TOL:g}); the distributed solution "
                    f"differs from the serial direct solve by {c['u_difference']:.1e} (relative, "
                    "2-norm). "
                    f"Distributed assembly {mpi['t_asm']:.1f} s wall (best of "
                    f"{len(mpi['t_asm_calls'])}), serial {ser['t_asm']:.1f} s; CPU "
                    f"{' and '.join('%.1f' % s_['cpu_total'] for s_ in pr)} s per rank against "
                    f"{ser['cpu_assemble']:.1f} s serial (all threads): where the wall time "
                    "exceeds the CPU time the process waited for a core."),
    }


def model_table(rho_over_h):
    """Predicted halo / owned volume for larger meshes and rank counts (δ = 2h)."""
    Ps = (2, 8, 64, 512, 4096)
    lines = ["| N³ cells | " + " | ".join(f"P = {P}" for P in Ps) + " |",
             "|---|" + "---|" * len(Ps)]
    for n in (16, 24, 48, 96, 192):
        w = (2.0 + 2.0 * rho_over_h) / n
        lines.append(f"| {n} | " + " | ".join(
            f"{model_prediction(P, w):.2f}" if 6 * n ** 3 >= P else "–" for P in Ps) + " |")
    return "\n".join(lines)



def model_summary(rho_over_h):
    """One generated sentence: up to which P (powers of 2) the halo stays below the owned part."""
    parts = []
    for n in (16, 24, 48, 96, 192):
        w = (2.0 + 2.0 * rho_over_h) / n
        P = 1
        while model_prediction(2 * P, w) < 1.0 and 2 * P <= 6 * n ** 3:
            P *= 2
        parts.append(f"N = {n}: P ≤ {P}")
    return ("Largest power-of-two rank count whose mean halo stays below the owned volume "
            "(halo fraction < 1, past which a rank walks more foreign elements than it owns): "
            + "; ".join(parts) + ".")

PAGE = """# Distributed assembly and solve (MPI + PETSc)

Produced by `python benchmarks/bench_distributed.py --write{sizes_arg}` (this page is generated;
rerun it to refresh the numbers). Machine: {machine}. Both ranks share the machine's two cores
with whatever else runs on it, so the times are indicative; the memory and halo columns are not
affected by load.

## How it works

`mpiexec -n P nlfem run scene.toml` (or `nlfem run --distributed`) runs
`nlfem.distributed.run`:

1. every rank holds the mesh (built on rank 0 and broadcast; O(N) memory) and partitions the
   elements by recursive coordinate bisection (`nlfem.distributed.rcb_partition`);
2. rank r builds its **halo submesh**: its elements plus every element whose centroid lies
   within δ + 2ρ of one of its centroids (ρ: the largest centroid–vertex distance), which
   contains every element a ray of length δ from one of its outer points can cross;
3. it assembles the contributions of its own outer points on that submesh with the serial
   kernels (`nlfem.assemble(sub_basis, model, elements=own)`), maps them to global dofs
   (element by element: the submesh keeps every element's vertex order, so P1 and P2 dofs
   correspond position by position) and adds them into a PETSc MPIAIJ matrix (block size 3)
   with `ADD_VALUES`; PETSc sends the rows other ranks own at assembly. Each row is
   preallocated with the sum of the ranks' counts for it (exact where one rank touches the
   row, an upper bound on the rows two ranks share; the final assembly compacts the storage);
4. the forms of the interface variants (every registered variant, `nlfem.core.registry.variants()`:
   `plain` has none, `alali-gunzburger`, `corrected`) are assembled rank by rank, none on the
   whole mesh: a form that is a sum over outer points
   (`alali-gunzburger`, `interface_matrix(elements=)`) on each rank's own elements; a form that
   rebuilds rows from the assembled ones (`corrected`, `corrected_matrix(rows=)`) on the rows
   each rank owns, read back from the PETSc matrix once it is assembled, with their local
   stiffness from the elements touching them, and added with `MatAXPY`;
5. the constrained system `K_FF u_F = f_F − K_FD x_D` (the serial one) is extracted with
   `MatCreateSubMatrix` and solved with CG + GAMG (the six rigid-body modes of the free nodes
   as near-null space, `MatNullSpace` from the coordinates) or GMRES(100) + GAMG for the
   non-symmetric variants, to the unpreconditioned relative residual;
6. the solution is gathered and rank 0 writes the same VTU/XDMF + JSON files as a serial run
   (the JSON has an extra `distributed` entry with every rank's figures), and prints the
   per-rank table (elements, halo, rows, entries, assembly and solve time, peak memory).

With `region=` (local–nonlocal coupling, `[model] region` in a scene) the spliced matrix
`K = P_N K_nl + (I − P_N) K_loc` (`nlfem.coupling.splice`) is assembled the same way: rank r
assembles the outer points of the elements it owns **among those the nonlocal rows N need**
(`outer_elements_for` on its own elements; only the rows of N are formed), on the halo
submesh of just those elements, and adds the rows of N; the rows it owns outside N come from
a scikit-fem local assembly on the elements touching them. The variants' forms add their
rows of N. A rank far from the region assembles no nonlocal element at all.

With `surface=` (`"corrected"` or `"symmetric"`, [free surfaces](surfaces.md), `[model] surface`
in a scene) the surface model comes last, as in the serial `nlfem.assemble`: each rank reads
back the rows it owns (with a region, those in N) within the surface width of the free
boundary, calls the surface form with `rows=` its own rows, their local stiffness and the band
elements whose outer points reach them, and adds the change on its rows. The mirrored ray pass
is split by rows: a band element near a cut between ranks is treated by every rank whose rows
it reaches.

`tests/test_distributed.py` checks on 2 ranks that the gathered matrix equals the serial
`nlfem.assemble` (same pattern, ≤ 1e-13 relative) for P1 and P2, homogeneous and per-element
materials and the Alali–Gunzburger interface variant, that the solves satisfy the serial
system to the solver tolerance, and that the bad set-ups (a rank without elements, a halo
larger than the mesh, petsc4py missing) give one clear error; on 2 and 3 ranks, that
`region=` with every registered variant (corrected, Alali–Gunzburger, plain; and the corrected
variant without a region) gives the serial matrix (same pattern, ≤ 1e-12 relative) and the serial
direct solve (≤ 1e-9 relative), the same for both surface models alone, the corrected one with the
corrected interface variant and inside a region (≤ 1e-12 relative; the symmetric model stays symmetric
and is solved by CG), that the ranks together assemble each outer element the
rows N need exactly once (none more), and that `mpiexec -n 2 nlfem run` on a scene with
`[model] region` and `variant = "corrected"` writes what the serial run writes.

## Scaling: 1 and 2 ranks, δ = 2h

{setup}

{table}

"serial" is `nlfem.assemble` with the default threads (2) and `nlfem.solve.solve(method="cg")`
(pyamg) in one process: the baseline the distributed runs are measured against. "assembly" is
wall time (halo, kernels and PETSc insertion, up to a barrier), the best of 2 calls in the
process for the serial and the distributed runs alike (`benchmarks/timing.py`; JIT warmed up
first); "kernel CPU per rank" is the
CPU time of the serial kernels on each rank (`time.process_time`), which measures the work
split independently of the load on the machine. The load average while this page was made
is in the machine line above. Peak RSS includes Python, numpy, scikit-fem, numba and PETSc
themselves.

## Cost model

Per rank, the assembly work is proportional to its **owned** outer points: each outer point
is assembled exactly once, on one rank, so the kernel time scales as 1/P. What does not
scale:

* the halo submesh, of width `w = δ + 2ρ` around the owned elements (ρ = {rho:.2f} h on these
  meshes, so `w = {w:.2f} h` at δ = 2h). It costs mesh data and ray walking (the rays of owned
  points cross it), not outer-point work. For an owned box it is the box grown by `w` on its
  faces inside the domain; the "predicted" column above is the mean of
  `vol(grown box) / vol(box) − 1` over the RCB boxes of the unit cube, next to the measured
  ratio of element counts;
* the entries a rank adds to rows another rank owns ("off-rank share", measured): they are
  computed once but sent by PETSc at assembly and preallocated on both sides. They come from
  the owned outer points within about δ + h of a partition face, so their share grows like the
  halo fraction (surface over volume of the owned box);
* the replicated mesh and vectors: O(N) per rank, against the matrix's ~nnz/row · N.

So the kernel time per rank is `T(P) ≈ T₁/P` (the "kernel CPU per rank" column), plus the
insertion of its entries (`t_insert`, which grows with the off-rank share `s(P)`: those entries
go through PETSc's stash and the network). The peak memory per rank is the larger of the
serial assembler's own peak on the rank's submesh and, during insertion, the rank's
contributions (12 B per entry added: 8-byte value, 4-byte column) plus its PETSc rows (12 B per
stored entry), on top of the interpreter, libraries and mesh. Each rank adds more than nnz/P
entries — its outer points reach rows across the partition face (with the dilatation form the
pattern of a point spans two horizons) — so the memory per rank falls more slowly than 1/P. More ranks pay
while the owned box is large against `w`, i.e. while the halo fraction stays well below 1. The
same halo model, evaluated for larger meshes and rank counts (mean halo / owned volume, δ = 2h):

{model}

{model_summary}

## Local–nonlocal coupling on 2 ranks: a composite

Produced by `python benchmarks/bench_distributed.py --composite --write{composite_arg}` (the rest
of the page is kept from `benchmarks/bench_distributed.json`). {composite_machine}

{composite_setup}

{composite_table}

{composite_summary}

"rows": vector rows (three per vertex); "nonlocal rows": rows in N; "rows rebuilt": the
corrected variant's rows in N (|d| < 2δ), which each rank reads back and rebuilds; "nnz stored": entries in the rank's rows of the final matrix; "outer
elements assembled": elements whose outer points the rank's nonlocal kernels ran on (serial: the
plan's outer elements); "a row split would need": what the rank would assemble if it built every
outer element its own rows of N need (the elements within δ of their supports) instead of its
share of them; "local-stiffness elements": elements of the scikit-fem assembly of its local and
rebuilt rows (serial: the whole mesh). "assembly" is wall time of everything `assemble` does on
the rank (halo, kernels, local rows, interface rows, PETSc insertion) in the faster of 2 calls
(the serial row: `nlfem.assemble(..., region=)`, best of 2 after a JIT warm-up on a tiny mesh;
each run in one fresh process, the ranks after a JIT warm-up launch), split into its phases
(halo & plan: the partition, the region's rows and outer elements, the halo submesh; kernels:
the nonlocal LPS rows; local rows: the scikit-fem rows outside N and the local rows of the
rebuilt ones; rebuilt rows: reading them back, the corrected form, `MatAXPY`; insertion: the
PETSc matrix). "assembly CPU" is the process CPU time of the whole call, "kernel CPU" that of
the nonlocal kernels. The serial solve is SuperLU (the reference solution), the distributed one
GMRES + GAMG. **The times are noisy**: the two ranks
and the serial run share the machine's two cores with other people's work (load average
above), so read them as indicative; the counts and the memory are not affected by load.
Peak RSS is that of the whole process after the assembly and after the solve (Python, numpy,
scikit-fem, numba, PETSc, the replicated mesh; the serial solve's includes the LU factors).
What does not shrink with more ranks: "halo & plan" and part of "rebuilt rows" evaluate the
region and the signed distance to Γ at every vertex of the (replicated) mesh on every rank, as
the serial run does once.

## GAMG-CG iterations against Poisson's ratio

{nusetup}

{nutable}
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mpi", nargs=3, help=argparse.SUPPRESS)
    ap.add_argument("--serial", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--composite-mpi", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--composite-serial", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--composite", action="store_true",
                    help="run only the coupled composite on 2 ranks (and serially); the other "
                         "tables come from benchmarks/bench_distributed.json")
    ap.add_argument("--composite-scene", default=COMPOSITE_SCENE,
                    help=f"scene of the composite (default {COMPOSITE_SCENE})")
    ap.add_argument("--composite-set", action="append", default=None, metavar="KEY=VALUE",
                    help="scene overrides (default: " + " ".join(COMPOSITE_SETS) + ")")
    ap.add_argument("--sizes", type=int, nargs="+", default=[12, 16])
    ap.add_argument("--nu-size", type=int, default=12)
    ap.add_argument("--write", action="store_true",
                    help="write docs/distributed.md and benchmarks/bench_distributed.json")
    ap.add_argument("--from-json", action="store_true",
                    help="regenerate the page from benchmarks/bench_distributed.json (no runs)")
    args = ap.parse_args(argv)
    if args.mpi:
        n, nu, out = args.mpi
        return single_mpi(int(n), None if nu == "None" else float(nu), out)
    if args.serial:
        return single_serial(int(args.serial[0]), args.serial[1])
    if args.composite_mpi:
        return composite_mpi(json.loads(args.composite_mpi[0]), args.composite_mpi[1])
    if args.composite_serial:
        return composite_serial(json.loads(args.composite_serial[0]), args.composite_serial[1])
    import tempfile

    saved = json.loads(RAW.read_text()) if RAW.exists() else {}
    composite = saved.get("composite")
    if args.composite:
        import numpy as np

        with tempfile.TemporaryDirectory() as tmp:
            launch([8, None], 2, tmp)                      # warm the JIT cache
            sets = list(COMPOSITE_SETS if args.composite_set is None else args.composite_set)
            spec = ["composite", args.composite_scene, sets]
            ser = launch(spec, 0, tmp)
            print(json.dumps({k: v for k, v in ser.items() if k != "u"}), flush=True)
            mpi = launch(spec, 2, tmp)
        us, ud = np.asarray(ser.pop("u")), np.asarray(mpi.pop("u"))
        load = " / ".join(f"{x:.1f}" for x in os.getloadavg())
        composite = {"scene": args.composite_scene, "overrides": sets,
                     "description": scene_description(args.composite_scene, sets), "serial": ser,
                     "mpi": mpi, "u_difference": float(np.linalg.norm(ud - us) /
                                                       np.linalg.norm(us)),
                     "machine": (f"Machine: {platform.machine()}, {os.cpu_count()} CPUs; load "
                                 f"average at the end (1 / 5 / 15 min): {load}.")}
        print(composite_table(composite))
        args.from_json = True
        if args.write:
            saved["composite"] = composite
            RAW.write_text(json.dumps(saved, indent=1))
    if args.from_json:
        rows, nus, args.sizes, args.nu_size = (saved["rows"], saved["nus"], saved["sizes"],
                                               saved["nu_size"])
        machine = saved["machine"]
    else:
        with tempfile.TemporaryDirectory() as tmp:
            launch([8, None], 2, tmp)                      # warm the JIT cache
            rows = []
            for n in args.sizes:
                rows.append(launch([n], 0, tmp))
                for P in (1, 2):
                    r = launch([n, None], P, tmp)
                    r["predicted"] = model_prediction(P, (2.0 + 2.0 * _rho_over_h()) / n)
                    rows.append(r)
                    print(json.dumps({k: v for k, v in r.items() if k != "per_rank"}),
                          flush=True)
            nus = [launch([args.nu_size, nu], 2, tmp) for nu in (0.0, 0.25, 0.45)]
        from petsc4py import PETSc

        petsc = ".".join(map(str, PETSc.Sys.getVersion()))
        load = " / ".join(f"{x:.1f}" for x in os.getloadavg())
        machine = (f"{platform.machine()}, {os.cpu_count()} CPUs, Python "
                   f"{platform.python_version()}, PETSc {petsc}; load average at the end "
                   f"(1 / 5 / 15 min): {load}")
    table, nutable = tables(rows, nus)
    print(table)
    print(nutable)
    if args.write and not args.from_json:
        RAW.write_text(json.dumps({"machine": machine, "sizes": args.sizes, "nu_size": args.nu_size,
                                   "rows": rows, "nus": nus, "composite": composite}, indent=1))
    if args.write or args.from_json:
        rho = _rho_over_h()
        setup = ("Unit cube, `MeshTet.init_tensor` with N cells per side (6 N³ tetrahedra), P1, "
                 "λ = 1.5, μ = 1, δ = 2h (h = 1/N); the dofs within δ of the boundary "
                 f"prescribed; body force (1, 1, 1); CG + GAMG to ‖r‖/‖f‖ ≤ {TOL:g}. "
                 "One thread per rank. Per-rank columns are rank 0 / rank 1.")
        nusetup = (f"N = {args.nu_size}, E = 1, the rest as above (ν = 0.25 has λ = μ: no "
                   "dilatation form).")
        sizes_arg = "" if args.sizes == [12, 16] else " --sizes " + " ".join(map(str, args.sizes))
        if composite is None:
            ctext = {"setup": "Not measured yet: run `python benchmarks/bench_distributed.py "
                              "--composite --write`.", "summary": ""}
            ctable, cmachine, carg = "", "", ""
        else:
            ctext, ctable, cmachine = (composite_text(composite), composite_table(composite),
                                       composite["machine"])
            carg = "" if (composite["scene"] == COMPOSITE_SCENE and
                          composite["overrides"] == list(COMPOSITE_SETS)) else (
                f" --composite-scene {composite['scene']}"
                + "".join(f" --composite-set {o}" for o in composite["overrides"]))
        DOC.write_text(PAGE.format(composite_setup=ctext["setup"], composite_table=ctable,
                                   composite_summary=ctext["summary"], composite_machine=cmachine,
                                   composite_arg=carg,
                                   machine=machine, setup=setup, table=table, nusetup=nusetup,
                                   nutable=nutable, sizes_arg=sizes_arg, rho=rho,
                                   w=2.0 + 2.0 * rho, model=model_table(rho),
                                   model_summary=model_summary(rho)))
        print(f"wrote {DOC}")
    return 0


def _rho_over_h():
    """ρ / h (largest centroid–vertex distance over the cell size) of init_tensor meshes."""
    import numpy as np
    import skfem

    g = np.linspace(0.0, 1.0, 3)
    m = skfem.MeshTet.init_tensor(g, g, g)
    pv = m.p[:, m.t]
    return float(np.sqrt(((pv - pv.mean(axis=1, keepdims=True)) ** 2).sum(axis=0)).max() * 2)


if __name__ == "__main__":
    sys.exit(main())
