"""A scene on N MPI ranks: :func:`run` (what ``mpiexec -n N nlfem run scene.toml`` calls).

The pipeline of :func:`nlfem.app.run.run` with the nonlocal matrix assembled
and solved by :mod:`nlfem.distributed` (PETSc); the mesh is built on rank 0 and
broadcast, the local (scikit-fem) comparison is solved on rank 0, and rank 0
writes the same files (VTU/XDMF + JSON) as a serial run, the JSON summary with
an extra ``distributed`` entry holding every rank's figures.
"""
from __future__ import annotations

import time

import numpy as np

from .backend import require_petsc

__all__ = ["run", "under_mpi", "rank_table"]


def under_mpi() -> bool:
    """True when this process was started by an MPI launcher with more than one rank.

    Read from the launcher's environment (Open MPI, MPICH/Hydra, Slurm), so that
    nothing is imported when nlfem runs serially.
    """
    import os

    for key in ("OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "MPI_LOCALNRANKS", "PMIX_SIZE"):
        v = os.environ.get(key)
        if v is not None and v.isdigit() and int(v) > 1:
            return True
    return False


def rank_table(stats) -> str:
    """The per-rank table ``nlfem run --distributed`` prints at the end.

    ``outer``: the elements whose outer points the rank assembled (its own elements, or
    with a region those the nonlocal rows need); ``assembly``: halo, nonlocal kernels,
    local rows, interface form and PETSc insertion.
    """
    lines = [f"  {'rank':>4} {'elements':>9} {'outer':>9} {'halo':>7} {'halo/own':>8} "
             f"{'rows':>8} {'nnz added':>10} {'assembly':>9} {'solve':>8} {'peak MiB':>9}"]
    for s in stats:
        t = sum(s.get(k, 0.0) for k in ("t_halo", "t_assemble", "t_local", "t_interface",
                                         "t_insert"))
        lines.append(f"  {s['rank']:>4d} {s['owned_elements']:>9d} "
                     f"{s.get('outer_elements', s['owned_elements']):>9d} "
                     f"{s['halo_elements']:>7d} "
                     f"{s['halo_fraction']:>8.2f} {s['rows']:>8d} {s['local_nnz']:>10d} "
                     f"{t:>8.2f}s {s.get('t_solve', 0.0):>7.2f}s {s['peak_mib']:>9.1f}")
    return "\n".join(lines)


def run(scene, out_dir=None, progress: bool = True, write: bool = True, force: bool = False,
        comm=None):
    """Solve ``scene`` on the ranks of ``comm`` (default ``PETSc.COMM_WORLD``); collective.

    Returns the :class:`nlfem.app.run.RunResult` on rank 0 (files written
    there) and None on the other ranks.  ``model.region`` (local–nonlocal coupling)
    and ``model.variant`` (every registered interface variant) are assembled as
    :func:`nlfem.distributed.assembly.assemble` describes; the JSON summary's
    ``coupling`` entry is the serial run's (``assembled_share``: the outer elements
    the ranks assembled, together, over the mesh's).
    """
    MPI, PETSc = require_petsc()
    from ..app import meshes
    from ..app.io import check_outputs
    from ..app.scene import scene_to_dict
    from ..app.accuracy import field_errors
    from ..app.problem import build_mesh, coupling_region, set_up
    from ..coupling.regions import element_mask
    from ..app.progress import Progress
    from ..app.run import RunResult, output_paths, write_outputs
    from ..fe import local_stiffness
    from ..solve import solve
    from . import assembly, solver

    comm = comm or PETSc.COMM_WORLD
    mcomm = comm.tompi4py()
    rank = comm.getRank()
    if write:
        check_outputs(output_paths(scene, out_dir), force)
    prog = Progress(progress and rank == 0)
    with prog.step("mesh", "building the mesh (rank 0) and sending it to every rank"):
        err, mesh = None, None
        if rank == 0:
            try:
                mesh = build_mesh(scene)
            except Exception as e:            # re-raised on every rank below
                err = e
        err = mcomm.bcast(err, root=0)
        if err is not None:
            raise err
        mesh = mcomm.bcast(mesh, root=0)
    pb = set_up(scene, mesh, prog)
    h, delta, mid, lam, mu, basis = pb.h, pb.delta, pb.mid, pb.lam, pb.mu, pb.basis
    D, x, f, model, options, f_nl = pb.D, pb.x, pb.f, pb.model, pb.options, pb.f_nl
    region = coupling_region(scene, mesh, delta, D)
    if region is not None:           # local–nonlocal coupling (splice): non-symmetric
        options.update(region=region)
    with prog.step("assemble", f"assembling the nonlocal matrix on {comm.getSize()} ranks "
                   f"(delta = {delta:.4g}, {scene.quadrature.strategy})"):
        dA = assembly.assemble(basis, model, comm=comm, **options)
    with prog.step("solve", "solving the nonlocal system (PETSc)"):
        t0 = time.perf_counter()
        u_nl, info_nl = solver.solve(dA, f_nl, D=D, x=x)
        dA.stats["t_solve"] = time.perf_counter() - t0
    dA.stats["peak_mib"] = assembly.peak_memory_mib()
    nnz = int(dA.mat.getInfo(PETSc.Mat.InfoType.GLOBAL_SUM)["nz_used"])
    stats = mcomm.gather(dA.stats, root=0)
    dA.mat.destroy()
    if rank != 0:
        return None
    with prog.step("assemble_local", "assembling the local stiffness"):
        K_loc = local_stiffness(basis, lam, mu)
    with prog.step("solve_local", "solving the local system"):
        u_loc, info_loc = solve(K_loc, f, D=D, x=x, method=scene.solver.method, basis=basis)
    coupling_info, region_mask = None, None
    if region is not None:
        region_mask = element_mask(mesh, region)
        ne = mesh.t.shape[1]
        coupling_info = {"region": scene_to_dict(scene)["model"]["region"],
                         "nonlocal_share": float(region_mask.sum() / ne),
                         "assembled_share": float(sum(s["outer_elements"] for s in stats) / ne),
                         "nonlocal_rows": int(sum(s["nonlocal_rows"] for s in stats) // 3)}
    errors, free_elems = field_errors(basis, scene, u_nl, u_loc, D)
    constrained_v = np.zeros(basis.N, dtype=bool)
    constrained_v[D] = True
    gamma = meshes.interface_band(mesh, mid, delta) if len(np.unique(mid)) > 1 else None
    keep = (int, float, str, bool, np.integer, np.floating)
    summary = {
        "scene": scene_to_dict(scene),
        "mesh": {"nverts": int(mesh.p.shape[1]), "nelems": int(mesh.t.shape[1]), "h": h,
                 "subdomains": {k: int(len(v)) for k, v in (mesh.subdomains or {}).items()}},
        "delta": delta, "delta_over_h": delta / h, "element": scene.mesh.element,
        "ndofs": int(basis.N), "nconstrained": int(D.size), "free_elements": int(free_elems.size),
        "nnz": nnz, "nnz_local": int(K_loc.nnz),
        "solver": {"nonlocal": {k: v for k, v in info_nl.items() if isinstance(v, keep)},
                   "local": {k: v for k, v in info_loc.items() if isinstance(v, keep)}},
        "errors": errors,
        "gamma_delta_elements": int(gamma.sum()) if gamma is not None else 0,
        "loads": pb.loads,
        "coupling": coupling_info,
        "times": dict(prog.times),
        "distributed": {"ranks": comm.getSize(), "per_rank": stats},
        "files": [],
    }
    result = RunResult(scene=scene, mesh=mesh, basis=basis, delta=delta, h=h, u_nonlocal=u_nl,
                       u_local=u_loc, material_id=mid, gamma_delta=gamma,
                       constrained=constrained_v, summary=summary,
                       nonlocal_region=region_mask)
    if write:
        write_outputs(result, out_dir, prog)
    return result
