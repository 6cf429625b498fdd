"""Running a scene: the nonlocal and the local solution on the same mesh, and the outputs.

:func:`run` sets the problem up (:func:`nlfem.app.problem.set_up`), assembles
and solves the nonlocal model (:func:`nlfem.assemble`, :func:`nlfem.solve.solve`)
and the local one (:func:`nlfem.fe.local_stiffness`), measures them
(:func:`nlfem.app.accuracy.field_errors`) and writes the result files
(VTU/XDMF and the JSON summary)::

    set_up → nlfem.assemble + solve (nonlocal) → local_stiffness + solve (local)
      → field_errors → write_run / write_summary
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import meshes
from .. import fe as _fe
from .. import solve as _solve
from ..core.assembly import assemble as _assemble
from ..coupling import plan
from .accuracy import field_errors
from .io import check_outputs, vertex_values, write_results, write_summary
from .problem import build_mesh, coupling_region, set_up
from .progress import Progress
from .scene import Scene, scene_to_dict

__all__ = ["run", "RunResult", "output_paths", "result_fields", "write_run", "write_outputs"]


@dataclass
class RunResult:
    """Everything :func:`run` computed: the fields, numbers and files."""

    scene: Scene
    mesh: object
    basis: object
    delta: float
    h: float
    u_nonlocal: np.ndarray
    u_local: np.ndarray
    material_id: np.ndarray
    gamma_delta: np.ndarray | None
    constrained: np.ndarray
    summary: dict
    files: list = field(default_factory=list)
    nonlocal_region: np.ndarray | None = None   # element mask of the coupling region (if any)


def _nnz(A) -> int:
    return int(A.nnz)


def _info_dict(info) -> dict:
    out = {}
    for k, v in dict(info or {}).items():
        if isinstance(v, (int, float, str, bool, np.integer, np.floating)) or v is None:
            out[k] = v
    return out


def run(scene: Scene, out_dir=None, progress: bool = True, write: bool = True,
        mesh=None, force: bool = True) -> RunResult:
    """Solve a scene: nonlocal (LPS) and local elasticity on the same mesh and constraints.

    Parameters
    ----------
    scene
        The validated scene.
    out_dir
        Output folder (default ``scene.output.directory``).
    progress
        Print the steps and show the assembler's progress bar.
    write
        Write the result files (``scene.output.formats``) and the JSON summary.
    mesh
        Use this mesh instead of building it from the scene.
    force
        Overwrite existing result files; with ``force=False`` an existing output
        is a ``FileExistsError`` raised *before* anything is computed.  Files are
        written atomically (:func:`nlfem.app.io.atomic_path`), so an interrupted
        run leaves no half-written file.

    Returns
    -------
    RunResult
        With ``summary`` holding errors (L² against the exact solution where
        there is one, and nonlocal − local), nnz, dofs, iterations and times.
    """
    assemble = _assemble
    local_stiffness, solve = _fe.local_stiffness, _solve.solve
    if write:
        check_outputs(output_paths(scene, out_dir), force)
    prog = Progress(progress)
    if mesh is None:
        with prog.step("mesh", "building the mesh"):
            mesh = build_mesh(scene)
    pb = set_up(scene, mesh, prog)
    h, delta, mid, lam, mu, basis = pb.h, pb.delta, pb.mid, pb.lam, pb.mu, pb.basis
    D, x, f, model, options, f_nl = pb.D, pb.x, pb.f, pb.model, pb.options, pb.f_nl
    symmetric = scene.model.variant == "plain" and scene.model.surface == "none"
    region = coupling_region(scene, mesh, delta, D)
    coupling_info = None
    if region is not None:           # local–nonlocal coupling (splice): non-symmetric
        pl = plan(basis, model, region)
        coupling_info = {"region": scene_to_dict(scene)["model"]["region"],
                         "nonlocal_share": pl.share, "assembled_share": pl.outer_share,
                         "nonlocal_rows": int(pl.nonlocal_rows.size)}
        options.update(region=region)
        symmetric = False
    with prog.step("assemble", f"assembling the nonlocal matrix (delta = {delta:.4g}, "
                   f"{scene.quadrature.strategy})"):
        options["options"] = replace(options["options"], progress=progress)
        K = assemble(basis, model, **options)
    with prog.step("solve", "solving the nonlocal system"):
        u_nl, info_nl = solve(K, f_nl, D=D, x=x, method=scene.solver.method, basis=basis,
                              symmetric=symmetric)
    with prog.step("assemble_local", "assembling the local stiffness"):
        K_loc = local_stiffness(basis, lam, mu)
    with prog.step("solve_local", "solving the local system"):
        u_loc, info_loc = solve(K_loc, f, D=D, x=x, method=scene.solver.method,
                              basis=basis)

    errors, free_elems = field_errors(basis, scene, u_nl, u_loc, D)
    constrained_v = np.zeros(basis.N, dtype=bool)
    constrained_v[D] = True
    n_mat = len(np.unique(mid))
    gamma = meshes.interface_band(mesh, mid, delta) if n_mat > 1 else None
    summary = {
        "scene": scene_to_dict(scene),
        "mesh": {"nverts": int(mesh.p.shape[1]), "nelems": int(mesh.t.shape[1]), "h": h,
                 "subdomains": {k: int(len(v)) for k, v in (mesh.subdomains or {}).items()}},
        "delta": delta,
        "delta_over_h": delta / h,
        "element": scene.mesh.element,
        "ndofs": int(basis.N),
        "nconstrained": int(D.size),
        "free_elements": int(free_elems.size),
        "nnz": _nnz(K),
        "nnz_local": _nnz(K_loc),
        "solver": {"nonlocal": _info_dict(info_nl), "local": _info_dict(info_loc)},
        "errors": errors,
        "gamma_delta_elements": int(gamma.sum()) if gamma is not None else 0,
        "loads": pb.loads,
        "coupling": coupling_info,
        "times": dict(prog.times),
        "files": [],
    }
    result = RunResult(scene=scene, mesh=mesh, basis=basis, delta=delta, h=h, u_nonlocal=u_nl,
                       u_local=u_loc, material_id=mid, gamma_delta=gamma,
                       constrained=constrained_v, summary=summary,
                       nonlocal_region=None if region is None else pl.region_elements)
    if write:
        write_outputs(result, out_dir, prog)
    return result


def output_paths(scene: Scene, out_dir=None) -> list[Path]:
    """The files :func:`run` writes for ``scene`` (results per format, then the JSON summary)."""
    out = Path(out_dir if out_dir is not None else scene.output.directory)
    paths = [out / f"{scene.output.name}.{fmt}" for fmt in scene.output.formats]
    if scene.output.summary:
        paths.append(out / f"{scene.output.name}.json")
    return paths


def result_fields(result: RunResult) -> tuple[dict, dict]:
    """Point data and cell data of a run, as written to VTU/XDMF."""
    b, mesh = result.basis, result.mesh
    pdata = {
        "u_nonlocal": vertex_values(b, result.u_nonlocal),
        "u_local": vertex_values(b, result.u_local),
        "u_difference": vertex_values(b, result.u_nonlocal - result.u_local),
        "constrained": result.constrained[b.nodal_dofs].any(axis=0).astype(np.int32),
    }
    sol = result.scene.load.manufactured
    if sol is not None:
        pdata["u_exact"] = sol.u(mesh.p).T.copy()
    cdata = {"material_id": result.material_id.astype(np.int32)}
    if result.gamma_delta is not None:
        cdata["gamma_delta"] = result.gamma_delta.astype(np.int32)
    if result.nonlocal_region is not None:
        cdata["nonlocal_region"] = result.nonlocal_region.astype(np.int32)
    return pdata, cdata


def write_run(result: RunResult, out_dir) -> list[Path]:
    """Write the result files of a run (one per format in ``scene.output.formats``)."""
    out = Path(out_dir)
    pdata, cdata = result_fields(result)
    files = []
    for fmt in result.scene.output.formats:
        path = out / f"{result.scene.output.name}.{fmt}"
        files.append(write_results(path, result.mesh, pdata, cdata))
    return files


def write_outputs(result: RunResult, out_dir, prog: Progress) -> None:
    """Write the fields (:func:`write_run`) and the JSON summary of a run; sets ``result.files``
    and ``result.summary["files"]``."""
    scene = result.scene
    out = Path(out_dir if out_dir is not None else scene.output.directory)
    with prog.step("write", "writing results"):
        result.files = write_run(result, out)
    result.summary["files"] = [str(p) for p in result.files]
    if scene.output.summary:
        result.files.append(write_summary(out / f"{scene.output.name}.json", result.summary))
