"""The ``nlfem`` command line: ``run``, ``study``, ``info`` and ``demo``.

Every failure ends with exit status 1 (2 for a wrong command line, 130 for
Ctrl-C) and one line ``nlfem: error: <message>`` on stderr; ``--debug`` shows the
traceback instead.  ``run`` and ``study`` refuse to overwrite existing result
files unless ``--force`` is given (checked before solving), and write every file
atomically (temporary name, then rename), so an interrupted run leaves no
half-written file.  ``--quiet`` silences progress output.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

__all__ = ["main", "build_parser", "demo_scene"]

from .demo import demo_scene  # noqa: E402  (the cube demo's scene, importable from here)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        self.exit(2, f"nlfem: error: {message} (see '{self.prog} --help')\n")


def _common(p: argparse.ArgumentParser, suppress: bool) -> None:
    d = argparse.SUPPRESS if suppress else False
    p.add_argument("-q", "--quiet", action="store_true", default=d,
                   help="no progress output (progress bars and step timings)")
    p.add_argument("--debug", action="store_true", default=d,
                   help="show the full traceback on errors")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``nlfem`` command."""
    from .. import __version__

    parser = _Parser(prog="nlfem",
                     description="Nonlocal (peridynamic, LPS) against local elasticity on "
                                 "tetrahedral meshes.",
                     epilog="Run 'nlfem COMMAND --help' for the options of a command.")
    parser.add_argument("--version", action="version", version=f"nlfem {__version__}")
    _common(parser, suppress=False)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("run", help="solve a scene; write VTU/XDMF and a JSON summary",
                       description="Solve the nonlocal and the local problem of a scene and "
                                   "write the fields (VTU/XDMF) and a JSON summary.")
    p.add_argument("scene", type=Path, help="scene file (TOML)")
    p.add_argument("-o", "--out", type=Path, default=None,
                   help="output folder (default: the scene's output.directory)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene field, e.g. --set mesh.n=4 (repeatable)")
    p.add_argument("--force", action="store_true",
                   help="overwrite existing result files (default: refuse before solving)")
    p.add_argument("--distributed", action="store_true",
                   help="assemble and solve with PETSc on the MPI ranks (the default under "
                        "mpiexec with more than one rank; needs petsc4py, see docs/install.md)")
    _common(p, suppress=True)

    p = sub.add_parser("study", help="convergence study over horizons: tables and plots",
                       description="Solve the scene for each horizon and write a table of "
                                   "errors, rates, times, nnz and iterations (Markdown, CSV) "
                                   "and a plot (PNG). With horizon.delta_over_h and a built-in "
                                   "mesh, the mesh is refined with delta (h = delta / ratio); "
                                   "otherwise the mesh is fixed. With --variants, every delta "
                                   "is solved once per model variant on the same mesh (a "
                                   "'variant' column, rates per variant, and err_band: the "
                                   "relative L2 error in the band |d| < 2 delta around the "
                                   "interface).")
    p.add_argument("scene", type=Path, help="scene file (TOML)")
    p.add_argument("--delta", type=float, nargs="+", required=True, metavar="DELTA",
                   help="the horizons, e.g. --delta 0.2 0.1 0.05")
    p.add_argument("--fixed-mesh", action="store_true",
                   help="keep the scene's mesh for every delta")
    p.add_argument("--variants", nargs="+", default=None, metavar="VARIANT",
                   help="compare model variants, e.g. --variants plain alali-gunzburger "
                        "corrected (default: the scene's model.variant); a variant other "
                        "than plain needs a mesh with two subdomains")
    p.add_argument("-o", "--out", type=Path, default=None,
                   help="output folder (default: the scene's output.directory)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene field, e.g. --set mesh.element=P2 (repeatable)")
    p.add_argument("--force", action="store_true",
                   help="overwrite existing study files (default: refuse before solving)")
    _common(p, suppress=True)

    p = sub.add_parser("info", help="mesh size, quality, subdomains and the cost of delta",
                       description="Describe a mesh (any meshio file, or the mesh of a scene "
                                   "file) and estimate what a horizon costs before anything "
                                   "is assembled.")
    p.add_argument("mesh", type=Path, help="mesh file (.msh, .vtu, ...) or scene file (.toml)")
    p.add_argument("--delta", type=float, nargs="+", default=None, metavar="DELTA",
                   help="horizons to estimate (default: 1, 2 and 3 times h)")
    p.add_argument("--element", choices=("P1", "P2"), default=None,
                   help="element for the estimate (default: P1, or the scene's)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    _common(p, suppress=True)

    from .demo import MODELS, SIZES

    p = sub.add_parser("demo", help="the built-in example: local FE, plain LPS and the "
                                    "recommended nonlocal model on a composite with free faces",
                       description="A stiff sphere in a soft cube on a clamped slab, pressed "
                                   "on its top face, the lateral faces free: solved with local "
                                   "P1 FE, plain LPS and a nonlocal model (default: the "
                                   "recommended one, the corrected interface variant with the "
                                   "symmetric surface model). Prints the relative differences "
                                   "to local FE in the cube, near the interface and near the "
                                   "free faces and which model to pick; writes nlfem-demo.png "
                                   "(a slice of the fields and differences), nlfem-demo.vtu and "
                                   "nlfem-demo.json into the output folder (overwriting them). "
                                   "--case cube runs the cube demo of release 0.2 instead (a "
                                   "cubic manufactured solution: the patch test).")
    p.add_argument("--size", choices=tuple(SIZES), default="medium",
                   help="mesh size: " + ", ".join(f"{k} ({v} cells per side)"
                                                  for k, v in SIZES.items())
                        + " (default medium; small is a quick check, δ then reaches the "
                          "sphere's curvature radius)")
    p.add_argument("--model", choices=tuple(MODELS), default="recommended",
                   help="the nonlocal model shown beside plain LPS: "
                        + "; ".join(f"{k}: {v[0]}" for k, v in MODELS.items())
                        + " (default recommended)")
    p.add_argument("-o", "--out", type=Path, default=Path("."),
                   help="output folder (default: the current folder)")
    p.add_argument("--case", choices=("composite", "cube"), default=None,
                   help="composite (default) or cube (the patch-test cube of release 0.2; "
                        "the options below select it)")
    cube = p.add_argument_group("the cube case (--case cube)")
    cube.add_argument("--n", type=int, default=None,
                      help="cells per side of the cube (default 8; the mesh adds the layer)")
    cube.add_argument("--delta-over-h", type=float, default=None,
                      help="horizon in units of the cell size (default 1)")
    cube.add_argument("--element", choices=("P1", "P2"), default=None, help="element (P1)")
    cube.add_argument("--jitter", type=float, default=None,
                      help="perturb interior vertices by up to JITTER * h (default 0.2; "
                           "0: uniform)")
    cube.add_argument("--strategy", choices=("rays", "indicator"), default=None,
                      help="quadrature strategy (default rays)")
    _common(p, suppress=True)
    return parser


# --------------------------------------------------------------------------- commands
def _cmd_run(args) -> int:
    from .scene import load_scene
    from .run import run

    scene = load_scene(args.scene, args.overrides)
    from ..distributed.run import under_mpi  # (imports neither mpi4py nor petsc4py)

    if args.distributed or under_mpi():
        from ..distributed.run import rank_table, run as run_distributed

        res = run_distributed(scene, out_dir=args.out, progress=not args.quiet,
                              force=args.force)
        if res is None:                  # ranks other than 0 print nothing
            return 0
        _print_summary(res.summary, title=scene.title or str(args.scene))
        print(f"  per rank ({res.summary['distributed']['ranks']} ranks):")
        print(rank_table(res.summary["distributed"]["per_rank"]))
        for f in res.files:
            print(f"wrote {f}")
        return 0
    res = run(scene, out_dir=args.out, progress=not args.quiet, force=args.force)
    _print_summary(res.summary, title=scene.title or str(args.scene))
    for f in res.files:
        print(f"wrote {f}")
    return 0


def _cmd_study(args) -> int:
    from .scene import load_scene
    from .convergence import study, study_markdown

    scene = load_scene(args.scene, args.overrides)
    res = study(scene, args.delta, out_dir=args.out, progress=not args.quiet,
                refine=False if args.fixed_mesh else None, force=args.force,
                variants=args.variants)
    print(study_markdown(res))
    for f in res.files:
        print(f"wrote {f}")
    return 0


def _cmd_info(args) -> int:
    from .io import cost_estimate, mesh_info, read_mesh

    path = args.mesh
    element = args.element or "P1"
    deltas = args.delta
    dilatation = True
    if path.suffix == ".toml":
        from .scene import load_scene
        from .problem import build_mesh
        from .meshes import mesh_size

        scene = load_scene(path)
        mesh = build_mesh(scene)
        element = args.element or scene.mesh.element
        dilatation = any(m.lam != m.mu for m in scene.materials)
        if deltas is None:
            deltas = [scene.horizon.value(mesh_size(mesh))]
    else:
        mesh = read_mesh(path)
    info = mesh_info(mesh)
    if deltas is None:
        deltas = [k * info["h"] for k in (1.0, 2.0, 3.0)]
    for d in deltas:
        if not d > 0:
            raise ValueError(f"--delta: every horizon must be > 0, got {d!r}")
    costs = [cost_estimate(mesh, d, element, dilatation) for d in deltas]
    coupling = _coupling_info(scene, mesh, element, deltas[0]) if path.suffix == ".toml" \
        else None
    interface = _interface_info(mesh)
    interfaces = interface.pop("interfaces") if interface is not None else []
    if args.json:
        print(json.dumps({"file": str(path), **info, "element": element, "cost": costs,
                          "coupling": coupling, "interface": interface,
                          "interfaces": interfaces}, indent=2))
        return 0
    print(f"mesh: {path}")
    print(f"  vertices {info['nverts']}, tetrahedra {info['nelems']}, "
          f"h = {info['h']:.4g} (edges {info['edge_min']:.4g} .. {info['edge_max']:.4g})")
    lo, hi = info["bbox"]
    print(f"  bounding box {_vec(lo)} .. {_vec(hi)}, volume {info['volume']:.4g}")
    print(f"  quality (radius ratio, 1 = regular): min {info['quality_min']:.3f}, "
          f"mean {info['quality_mean']:.3f}")
    subs = ", ".join(f"{k} ({v})" for k, v in info["subdomains"].items()) or "none"
    bnds = ", ".join(f"{k} ({v})" for k, v in info["boundaries"].items()) or "none"
    print(f"  subdomains: {subs}")
    print(f"  boundary groups: {bnds}")
    print(f"  boundary names (loads, layers): {', '.join(info['boundary_names']) or 'none'}")
    print(f"cost of the nonlocal matrix ({element}, "
          f"{'with' if dilatation else 'without'} the dilatation form; estimates before "
          "assembly):")
    print(f"  {'delta':>10} {'delta/h':>8} {'ndofs':>9} {'nnz/row':>9} {'nnz(K)':>12} "
          f"{'memory':>10} {'asm peak':>10} {'local nnz':>12}")
    for c in costs:
        print(f"  {c['delta']:>10.4g} {c['delta_over_h']:>8.2f} {c['ndofs']:>9d} "
              f"{c['nnz_per_row']:>9.0f} {c['nnz_estimate']:>12.3g} "
              f"{c['memory_mib']:>7.1f} MiB {c['assembly_peak_mib']:>6.0f} MiB "
              f"{c['nnz_local']:>12.3g}")
    if interfaces:
        print(f"interfaces ({len(interfaces)}; shapes and radii fitted to the facet vertices "
              "by least squares):")
        for itf in interfaces[:MAX_INTERFACE_LINES]:
            print("  " + _interface_line(itf))
        if len(interfaces) > MAX_INTERFACE_LINES:
            print(f"  ... {len(interfaces) - MAX_INTERFACE_LINES} more (--json lists all)")
    if interface is not None:
        rc = interface["curvature_radius"]
        plus = interface["plus"]
        if not isinstance(plus, str):
            plus = f"{plus[0]} .. {plus[-1]} ({len(plus)} subdomains)"
        print(f"interface {interface['minus']} | {plus}: {interface['facets']} "
              f"facets, area {interface['area']:.4g}, " + (
                  "flat" if rc is None else
                  f"curvature radius ≈ {rc:.4g} ({interface['curvature_estimate']}); variant "
                  f"'corrected' needs delta < {rc / 2:.4g} (2 delta below it)"))
    if coupling is not None:
        print(f"coupling region {coupling['region']} (delta = {coupling['delta']:.4g}):")
        print(f"  {coupling['nonlocal_share']:.1%} of the elements nonlocal "
              f"({coupling['nonlocal_rows']} of {coupling['scalar_dofs']} nodes' rows)")
        print(f"  predicted nonlocal assembly cost: {coupling['assembled_share']:.1%} of the "
              f"fully nonlocal ({coupling['assembled_elements']} elements' outer points)")
    return 0


#: interfaces listed one per line by ``nlfem info`` (the rest only with --json)
MAX_INTERFACE_LINES = 12


def _interface_info(mesh):
    """Γ of ``mesh`` (None without two sides: :func:`nlfem.app.meshes.interface_sides`).

    Its sides, facets, area and curvature radius (None when flat), which bounds δ for
    ``variant="corrected"``, and under ``interfaces`` each pair of subdomains that meet
    with :func:`nlfem.app.meshes.fit_interface` (shape, radius, facets, area).  The
    curvature radius is the smallest fitted radius when every fit is good (rms below
    2 % of the radius), otherwise
    :meth:`nlfem.interface.geometry.FacetInterface.curvature_radius` (the median over
    the edges of Γ of ``|x_i − x_j| / |n_i − n_j|``).
    """
    import math

    from ..interface.geometry import FacetInterface
    from .meshes import fit_interface, interface_sides, subdomain_interfaces

    try:
        minus, plus = interface_sides(mesh)
    except ValueError:
        return None
    gam = FacetInterface(mesh, minus, plus)
    fits = [{"between": [a, b], **fit_interface(mesh, f)}
            for (a, b), f in subdomain_interfaces(mesh).items()]
    if fits and all(f["rms"] < 0.02 for f in fits):
        rc, how = min(f["radius"] for f in fits), "smallest fitted radius"
    else:
        rc, how = gam.curvature_radius(), "median over the edges of Γ"
    for f in fits:
        if math.isinf(f["radius"]):
            f["radius"] = None
    one = (lambda names: names[0] if len(names) == 1 else list(names))
    return {"minus": one(minus), "plus": one(plus), "facets": int(gam.facets.size),
            "area": float(sum(f["area"] for f in fits)),
            "curvature_radius": None if math.isinf(rc) else float(rc),
            "curvature_estimate": how, "interfaces": fits}


def _interface_line(itf: dict) -> str:
    """One interface of ``nlfem info``: the subdomains, facets, area and fitted shape."""
    a, b = itf["between"]
    head = f"{a} | {b}: {itf['facets']} facets, area {itf['area']:.4g}, "
    if itf["shape"] == "plane":
        return head + f"plane (normal {_vec(itf['axis'])})"
    where = (f"center {_vec(itf['center'])}" if itf["shape"] == "sphere"
             else f"axis ({', '.join(f'{a:.3f}' for a in itf['axis'])}) through "
             f"{_vec(itf['center'])}")
    return head + f"{itf['shape']} R = {itf['radius']:.4g} ({where}, rms {itf['rms']:.1e})"


def _coupling_info(scene, mesh, element: str, delta: float):
    """Share of ``scene.model.region`` and its predicted nonlocal cost (None without a region)."""
    if scene.model.region is None:
        return None
    from ..coupling import plan
    from ..core.model import LPS
    from .problem import coupling_region, make_basis

    basis = make_basis(mesh, element)
    region = coupling_region(scene, mesh, delta, None)
    pl = plan(basis, LPS(delta, 1.0, 1.0), region)
    return {"region": {scene.model.region[0]: scene.model.region[1]
                       if not isinstance(scene.model.region[1], tuple)
                       else list(scene.model.region[1])},
            "delta": delta, "nonlocal_share": pl.share, "assembled_share": pl.outer_share,
            "assembled_elements": int(pl.outer_elements.size),
            "nonlocal_rows": int(pl.nonlocal_rows.size), "scalar_dofs": int(basis.N // 3)}


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


#: the options of the cube demo and their defaults (``nlfem demo --case cube``)
CUBE_DEFAULTS = {"n": 8, "delta_over_h": 1.0, "element": "P1", "jitter": 0.2,
                 "strategy": "rays"}


def _cmd_demo(args) -> int:
    given = [k for k in CUBE_DEFAULTS if getattr(args, k, None) is not None]
    if args.case == "composite" and given:
        raise ValueError(f"--{given[0].replace('_', '-')}: an option of --case cube, not of "
                         "the composite demo")
    if args.case == "cube" or given:
        return _demo_cube(args)
    from .demo import run_demo

    t0 = time.perf_counter()
    res = run_demo(args.size, args.model, out=args.out, progress=not args.quiet)
    print(res.table)
    print(res.summary["pick"])
    for f in res.files:
        print(f"wrote {f}")
    print(f"total time {time.perf_counter() - t0:.1f} s")
    return 0


def _demo_cube(args) -> int:
    from .demo import demo_scene
    from .run import run

    o = {k: CUBE_DEFAULTS[k] if getattr(args, k, None) is None else getattr(args, k)
         for k in CUBE_DEFAULTS}
    if o["n"] < 1:
        raise ValueError(f"--n: must be a positive integer, got {o['n']}")
    if not o["delta_over_h"] > 0:
        raise ValueError(f"--delta-over-h: must be > 0, got {o['delta_over_h']}")
    scene = demo_scene(o["n"], o["delta_over_h"], o["element"], o["strategy"], o["jitter"])
    t0 = time.perf_counter()
    res = run(scene, out_dir=args.out, progress=not args.quiet)
    _print_summary(res.summary, title=scene.title)
    for f in res.files:
        print(f"wrote {f}")
    print(f"total time {time.perf_counter() - t0:.1f} s")
    return 0


def _print_summary(s: dict, title: str) -> None:
    m, e, t = s["mesh"], s["errors"], s["times"]
    sv = s["solver"]
    print(title)
    print(f"  mesh: {m['nelems']} tetrahedra, {m['nverts']} vertices, h = {m['h']:.4g}; "
          f"{s['element']}, {s['ndofs']} dofs ({s['nconstrained']} prescribed)")
    print(f"  horizon delta = {s['delta']:.4g} ({s['delta_over_h']:.3g} h)"
          + (f"; {s['gamma_delta_elements']} elements in Gamma_delta"
             if s.get("gamma_delta_elements") else ""))
    exact = "l2_nonlocal_vs_exact" in e
    head = "L2 error vs exact" if exact else "L2 norm"
    print(f"  {'':16} {head:>18} {'nnz':>10} {'assembly':>9} {'solve':>8} {'iters':>6}")
    rows = (("nonlocal (LPS)", e.get("l2_nonlocal_vs_exact") if exact else e.get("l2_nonlocal"),
             s["nnz"],
             t.get("assemble"), t.get("solve"), sv["nonlocal"].get("iterations")),
            ("local (FE)", e.get("l2_local_vs_exact") if exact else e.get("l2_local"),
             s["nnz_local"], t.get("assemble_local"), t.get("solve_local"),
             sv["local"].get("iterations")))
    for name, err, nnz, ta, ts, it in rows:
        print(f"  {name:16} {_num(err):>18} {nnz:>10d} {_sec(ta):>9} {_sec(ts):>8} "
              f"{'' if it is None else it:>6}")
    if "l2_nonlocal_vs_exact_free" in e:
        print(f"  away from the layer ({s['free_elements']} elements): L2 error nonlocal "
              f"{e['l2_nonlocal_vs_exact_free']:.3e}, local {e['l2_local_vs_exact_free']:.3e}")
    print(f"  nonlocal - local: L2 {e['l2_nonlocal_minus_local']:.3e} "
          f"(relative {e['relative_nonlocal_minus_local']:.3e})")
    if exact and e["relative_nonlocal_minus_local"] < 1e-10:
        print("  (they agree to round-off: for a cubic u the LPS operator equals the Navier "
              "operator away from the layer -- the patch test -- and on a uniform mesh both "
              "discrete solutions reproduce the nodal interpolant)")


def _num(v) -> str:
    return "–" if v is None else f"{v:.3e}"


def _sec(v) -> str:
    return "–" if v is None else f"{v:.2f} s"


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    """``nlfem: warning: MESSAGE`` on one line (``warnings.formatwarning`` of the command)."""
    return "nlfem: warning: " + " ".join(str(message).split()) + "\n"


COMMANDS = {"run": _cmd_run, "study": _cmd_study, "info": _cmd_info, "demo": _cmd_demo}


def main(argv=None) -> int:
    """Entry point of the ``nlfem`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    previous = warnings.formatwarning
    if not args.debug:     # warnings as one line each, like the errors (no source line)
        warnings.formatwarning = _one_line_warning
    try:
        return _dispatch(args)
    finally:
        warnings.formatwarning = previous


def _dispatch(args) -> int:
    """Run the command; bad input and Ctrl-C become one line and an exit status."""
    try:
        return COMMANDS[args.command](args)
    except (ValueError, KeyError, FileNotFoundError, TypeError, RuntimeError, ImportError,
            OSError, MemoryError) as err:
        if args.debug:
            raise
        msg = err.args[0] if isinstance(err, KeyError) and err.args else str(err)
        if isinstance(err, OSError) and err.filename:
            msg = f"{err.strerror}: {err.filename}"
        msg = " ".join(str(msg).split()) or type(err).__name__
        print(f"nlfem: error: {msg}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        if args.debug:
            raise
        # a progress bar may hold the current line: start a new one
        print(("" if args.quiet else "\n")
              + "nlfem: error: interrupted (Ctrl-C); no partial result files were left",
              file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
