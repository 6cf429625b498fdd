r"""``nlfem demo``: what the nonlocal models do, on a small composite with free faces.

The specimen (:func:`specimen`): the unit cube with a stiff sphere at its centre
(radius 1/3, E = 10 inside, 1 outside, ν = 0.3), 1/6 away from every face of the cube.
The cube stands on a slab ``z ∈ [−2δ, 0]`` that is held at u = 0 (the volume
constraint of the nonlocal models, the clamped base of the local one); a traction
``(0, 0, −0.02)`` presses on its top face ``z = 1``; the four lateral faces are free.
δ = 1.5 h, as in the composite specimen of ``docs/surfaces.md``.

The mesh needs no mesh generator: a structured grid whose cells are split into six
tetrahedra along the diagonal that points to the centre of the cube, then mapped so
that the cube of side 2/3 around the centre becomes the sphere (a point ``p`` at
max-norm ``r∞`` from the centre moves to the Euclidean radius ``r∞`` inside the
sphere, with a blend back to the identity at the faces of the cube).  The facets
between the inclusion and the matrix have their vertices on the sphere, so the mesh
conforms to the (faceted) interface Γ, and the same mesh is built on every machine.

:func:`run_demo` solves the specimen with local P1 FE (scikit-fem), plain LPS and one
nonlocal model of :data:`MODELS` (default ``"recommended"``: the corrected interface
variant with the symmetric surface model, see ``docs/choosing.md``), and reports the
relative L² difference of each nonlocal solution to the local one in the cube, in the
band |d| < 2δ around Γ and within 2δ of the free faces, with a figure (a slice of the
three fields and of the two differences), a VTU file and a JSON file of the numbers.

The cube demo of release 0.2 (a homogeneous cube with a cubic manufactured solution,
the patch test) is :func:`demo_scene` / :func:`run_cube`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from itertools import permutations
from pathlib import Path

import numpy as np

__all__ = ["SIZES", "MODELS", "Specimen", "specimen", "spherified_cube", "nonlocal_matrix",
           "solve_model", "differences", "run_demo", "DemoResult", "pick_line",
           "plane_slice", "make_figure", "demo_scene", "run_cube"]

#: ``--size`` → cells per unit length (a multiple of 6: the sphere's radius is n/3 cells)
SIZES = {"small": 6, "medium": 12, "large": 18}
#: the nonlocal models the demo can show beside plain LPS:
#: name → (label, interface variant or None, surface variant or None)
MODELS = {
    "recommended": ("corrected interface + symmetric surface", "corrected", "symmetric"),
    "corrected": ("corrected interface + corrected surface", "corrected", "corrected"),
    "interface": ("corrected interface alone", "corrected", None),
    "symmetric": ("symmetric surface alone", None, "symmetric"),
    "published": ("published interface (Alali–Gunzburger)", "alali-gunzburger", None),
    "exact": ("exact interface + exact surface (symmetric)", "exact", "exact"),
}
PLAIN_LABEL = "plain LPS"
LOCAL_LABEL = "local P1 FE"

E_MATRIX, E_INCLUSION, NU = 1.0, 10.0, 0.3
TRACTION = (0.0, 0.0, -0.02)
DELTA_OVER_H = 1.5
RADIUS = 1.0 / 3.0
CENTER = (0.5, 0.5, 0.5)
#: the regions the differences are reported on: key → label
REGIONS = {"body": "cube", "band": "near Γ (|d| < 2δ)", "faces": "near the free faces (< 2δ)"}
#: short names of the regions (figure, table)
SHORT = {"body": "cube", "band": "near Γ", "faces": "near free faces"}
#: output names (in the output folder)
STEM = "nlfem-demo"


# --------------------------------------------------------------------------- the mesh
def _radial_kuhn(xs, ys, zs, center):
    """The grid ``xs × ys × zs`` split into six tetrahedra per cell (Kuhn), each cell's
    diagonal starting at its corner nearest ``center`` (so that no tetrahedron has all
    four vertices on the surface of a cube of cells around ``center``)."""
    nx, ny, nz = len(xs), len(ys), len(zs)
    X, Y, Z = np.meshgrid(xs, ys, zs, indexing="ij")
    p = np.vstack([X.ravel(), Y.ravel(), Z.ravel()])
    cells = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), np.arange(nz - 1), indexing="ij")
    base = np.vstack([c.ravel() for c in cells])
    start = np.vstack([(np.abs(ax[b + 1] - c) < np.abs(ax[b] - c)).astype(np.int64)
                       for ax, b, c in zip((xs, ys, zs), base, center)])

    def index(off):
        i, j, k = base + off
        return (i * ny + j) * nz + k

    tets = []
    for perm in permutations(range(3)):
        off = start.copy()
        verts = [index(off)]
        for ax in perm:
            off = off.copy()
            off[ax] = 1 - off[ax]
            verts.append(index(off))
        tets.append(np.vstack(verts))
    return p, np.hstack(tets)


def spherified_cube(n: int, layer_cells: int, radius_cells: int | None = None):
    """The unit cube (``n`` cells per side) with a sphere at its centre, on a slab.

    Parameters
    ----------
    n
        Cells per side of the unit cube; even, and a multiple of 3 when
        ``radius_cells`` is left out.
    layer_cells
        Cells of the slab ``z ∈ [−layer_cells/n, 0]`` below the cube.
    radius_cells
        Radius of the sphere in cells (default ``n / 3``); at least 1 and at most
        ``n/2 − 1`` (the blend back to the cube needs a cell).

    Returns
    -------
    skfem.MeshTet
        With subdomains ``"matrix"`` (the cube outside the sphere, and the slab) and
        ``"inclusion"``; the mesh conforms to the planes of the grid (z = 0 among them)
        and to Γ, whose facets have their vertices on the sphere.
    """
    import skfem

    if isinstance(n, bool) or int(n) != n or n < 4 or n % 2:
        raise ValueError(f"n must be an even integer >= 4, got {n!r}")
    n = int(n)
    if radius_cells is None:
        if n % 3:
            raise ValueError(f"n must be a multiple of 6 for a sphere of radius 1/3, got {n}")
        radius_cells = n // 3
    if not 1 <= radius_cells <= n // 2 - 1:
        raise ValueError(f"radius_cells must lie in [1, {n // 2 - 1}], got {radius_cells!r}")
    if isinstance(layer_cells, bool) or int(layer_cells) != layer_cells or layer_cells < 0:
        raise ValueError(f"layer_cells must be an integer >= 0, got {layer_cells!r}")
    h = 1.0 / n
    x = np.linspace(0.0, 1.0, n + 1)
    z = np.linspace(-layer_cells * h, 1.0, n + layer_cells + 1)
    c = np.asarray(CENTER)
    p0, t = _radial_kuhn(x, x, z, c)
    a, b = radius_cells * h, 0.5
    d = p0 - c[:, None]
    rinf = np.abs(d).max(axis=0)
    r2 = np.linalg.norm(d, axis=0)
    scale = np.divide(rinf, r2, out=np.ones_like(r2), where=r2 > 0)
    w = np.clip((b - rinf) / (b - a), 0.0, 1.0)        # 1 inside the sphere, 0 at the faces
    p = c[:, None] + d * scale ** w
    inside = np.abs(p0[:, t].mean(axis=1) - c[:, None]).max(axis=0) < a
    mesh = skfem.MeshTet(np.ascontiguousarray(p), np.ascontiguousarray(t))
    return mesh.with_subdomains({"matrix": np.flatnonzero(~inside),
                                 "inclusion": np.flatnonzero(inside)})


# --------------------------------------------------------------------------- the problem
@dataclass
class Specimen:
    """The demo's problem: mesh, basis, materials, load, constraints and regions."""

    n: int
    h: float
    delta: float
    mesh: object
    basis: object
    lam: np.ndarray
    mu: np.ndarray
    gamma: object
    F: np.ndarray
    D: np.ndarray
    regions: dict = field(default_factory=dict)

    @property
    def model(self):
        """The :class:`nlfem.LPS` of the specimen."""
        from ..core.model import LPS

        return LPS(self.delta, self.lam, self.mu)


def specimen(n: int = 12, delta_over_h: float = DELTA_OVER_H) -> Specimen:
    """The composite of ``nlfem demo`` at ``n`` cells per unit length (a multiple of 6).

    ``regions``: element indices of the cube (``"body"``), of the band |d| < 2δ around Γ
    in the cube (``"band"``) and of the elements of the cube within 2δ of a free face
    (``"faces"``: x = 0, x = 1, y = 0, y = 1, z = 1), all by centroid.
    """
    import skfem

    from ..core.model import lame_from_young
    from ..interface.geometry import FacetInterface
    from ..loads import traction_load

    if isinstance(n, bool) or int(n) != n or n < 6 or n % 6:
        raise ValueError(f"n must be a multiple of 6 (6, 12, 18, ...), got {n!r}")
    if not (isinstance(delta_over_h, (int, float)) and 0 < delta_over_h <= 3):
        raise ValueError(f"delta_over_h must be a number in (0, 3], got {delta_over_h!r}")
    n = int(n)
    h = 1.0 / n
    delta = float(delta_over_h) * h
    layer = max(1, int(np.ceil(2.0 * delta / h - 1e-9)))
    mesh = spherified_cube(n, layer)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    ne = mesh.t.shape[1]
    lm, mm = lame_from_young(E_MATRIX, NU)
    li, mi = lame_from_young(E_INCLUSION, NU)
    lam, mu = np.full(ne, lm), np.full(ne, mm)
    inc = mesh.subdomains["inclusion"]
    lam[inc], mu[inc] = li, mi
    gamma = FacetInterface(mesh, "matrix", "inclusion")
    F = traction_load(basis, "zmax", list(TRACTION))
    D = np.flatnonzero(basis.doflocs[2] < 1e-9 * h)
    cen = mesh.p[:, mesh.t].mean(axis=1)
    body = np.flatnonzero(cen[2] > 0)
    dist_faces = np.min(np.vstack([cen[0], 1 - cen[0], cen[1], 1 - cen[1], 1 - cen[2]]), axis=0)
    regions = {"body": body,
               "band": np.intersect1d(body, np.flatnonzero(
                   np.abs(gamma.signed_distance(cen)) < 2 * delta)),
               "faces": np.intersect1d(body, np.flatnonzero(dist_faces < 2 * delta))}
    return Specimen(n, h, delta, mesh, basis, lam, mu, gamma, F, D, regions)


def nonlocal_matrix(sp: Specimen, name: str, K_plain=None, progress: bool = False,
                    threads: int | None = None, cache: dict | None = None):
    """The matrix of ``name`` (``"plain"`` or a key of :data:`MODELS`) and whether it is
    symmetric: the matrix ``nlfem.assemble(basis, model, interface=, surface=)`` returns.

    With ``K_plain`` (the plain LPS matrix of ``sp``) nothing is assembled twice: a model
    with a surface model starts from the rows with mirrored ray weights, ``K_s`` (the
    symmetric surface model's matrix, made from ``K_plain`` by the mirrored-weight pass over
    the elements whose ball is cut; kept in ``cache["mirrored"]`` for the next model), and
    :func:`nlfem.core.assembly.add_models` adds the interface variant and the surface model
    on it, as ``nlfem.assemble`` does after its one weighted ray pass.
    """
    from ..core.assembly import add_models, assemble
    from ..core.quadrature import Quadrature
    from ..core.options import Interface, Options, Surface

    options = Options(threads=threads, progress=progress)
    if K_plain is None:
        K_plain = assemble(sp.basis, sp.model, options=options)
    if name == "plain":
        return K_plain, True
    if name not in MODELS:
        raise ValueError(f"unknown demo model {name!r}; choose one of "
                         f"{', '.join(['plain', *MODELS])}")
    _, variant, surface = MODELS[name]
    iface = None if variant is None else Interface(sp.gamma, variant)
    surf = None if surface is None else Surface(surface)
    quad = Quadrature()
    K = K_plain
    if variant == "exact":                       # builds the whole matrix itself
        return add_models(sp.basis, sp.model, None, quad, iface, surf, options=options), True
    if surf is not None:
        cache = {} if cache is None else cache
        if "mirrored" not in cache:
            cache["mirrored"] = add_models(sp.basis, sp.model, K_plain, quad, None,
                                           Surface("symmetric"), options=options)
        K = cache["mirrored"]
    A = add_models(sp.basis, sp.model, K, quad, iface, surf, options=options,
                   weighted=surf is not None)
    return A, (iface is None or variant == "exact") and surface in (None, "symmetric", "exact")


def solve_model(sp: Specimen, A, symmetric: bool, local: bool = False):
    """``A u = F`` with the slab held at zero: direct for the local matrix, AMG-CG
    (symmetric) or AMG-GMRES otherwise (preconditioned by the local elasticity, to a
    relative residual of 1e-10).  Returns ``(u, info)``."""
    from ..solve import solve

    if local:
        return solve(A, sp.F, sp.D, method="direct", symmetric=True)
    return solve(A, sp.F, sp.D, method="cg" if symmetric else "gmres", tol=1e-10,
                 maxiter=2000, basis=sp.basis, model=sp.model, symmetric=symmetric)


def _rel_l2(basis, u, ref, elements) -> float:
    """``‖u − ref‖ / ‖ref‖`` in L² over ``elements`` (P1 fields, the basis' quadrature)."""
    uq = np.asarray(basis.interpolate(u))
    rq = np.asarray(basis.interpolate(ref))
    dx = basis.dx[elements]
    num = (((uq - rq)[:, elements] ** 2).sum(axis=0) * dx).sum()
    den = ((rq[:, elements] ** 2).sum(axis=0) * dx).sum()
    return float(np.sqrt(num / den))


def differences(sp: Specimen, u, u_local) -> dict:
    """Relative L² difference of ``u`` to ``u_local`` on each region of :data:`REGIONS`."""
    return {k: _rel_l2(sp.basis, u, u_local, sp.regions[k]) for k in REGIONS}


# --------------------------------------------------------------------------- the run
@dataclass
class DemoResult:
    """What :func:`run_demo` computed: the specimen, the fields, the numbers and the files."""

    specimen: Specimen
    model: str
    fields: dict
    summary: dict
    files: list

    @property
    def table(self) -> str:
        """The printed comparison (the lines ``nlfem demo`` prints before ``wrote ...``)."""
        return self.summary["table"]


def pick_line(summary: dict) -> str:
    """The one line that says which model to pick, from the measured differences."""
    m = summary["models"]
    name = summary["model"]
    mine, plain = m[name]["differences"], m["plain"]["differences"]
    label = m[name]["label"]
    better = [k for k in REGIONS if mine[k] < plain[k]]
    if len(better) == len(REGIONS):
        ratio = plain["body"] / mine["body"] if mine["body"] > 0 else float("inf")
        return (f"pick: {label} ({m[name]['call']}): {ratio:.1f}x closer to local FE than "
                f"plain LPS in the cube ({_pct(mine['body'])} against {_pct(plain['body'])}), "
                f"closer near Γ and near the free faces too; why it is the default: "
                f"docs/choosing.md")
    worse = ", ".join(REGIONS[k] for k in REGIONS if k not in better)
    return (f"pick: not {label} on this mesh: it is farther from local FE than plain LPS "
            f"{worse} ({_pct(mine['body'])} against {_pct(plain['body'])} in the cube); "
            f"'nlfem demo --model recommended' and docs/choosing.md say which model to use")


def _pct(x: float) -> str:
    return f"{100 * x:.2f} %"


def _call(name: str) -> str:
    if name == "plain":
        return "nlfem.assemble(basis, model)"
    _, variant, surface = MODELS[name]
    parts = []
    if variant is not None:
        parts.append(f'interface=nlfem.Interface(Γ, "{variant}")')
    if surface is not None:
        parts.append(f'surface="{surface}"')
    return ", ".join(parts)


def _table(sp: Specimen, summary: dict) -> str:
    s = summary["specimen"]
    lines = [
        "nlfem demo: a stiff sphere (E = 10) in a soft cube (E = 1), free lateral faces, "
        "pressed on top",
        f"  mesh: {s['tetrahedra']} tetrahedra, h = {s['h']:.4g}; P1, {s['dofs']} dofs "
        f"({s['prescribed']} prescribed: the slab z < 0); delta = {s['delta']:.4g} "
        f"({s['delta_over_h']:.3g} h)",
        "  relative L2 difference to local P1 FE:",
        f"  {'model':42} {'cube':>8} {'near Γ':>8} {'free faces':>11}  {'matrix':9} "
        f"{'solver':12} {'assembly':>9} {'solve':>8}",
    ]
    loc = summary["models"]["local"]
    lines.append(f"  {LOCAL_LABEL:42} {'0':>8} {'0':>8} {'0':>11}  {'symmetric':9} "
                 f"{'direct':12} {_sec(loc['assembly_s']):>9} {_sec(loc['solve_s']):>8}")
    for key in ("plain", summary["model"]):
        r = summary["models"][key]
        d = r["differences"]
        solver = f"{r['solver']} {r['iterations']}"
        lines.append(f"  {r['label']:42} {_pct(d['body']):>8} {_pct(d['band']):>8} "
                     f"{_pct(d['faces']):>11}  {'symmetric' if r['symmetric'] else 'non-sym.':9} "
                     f"{solver:12} {_sec(r['assembly_s']):>9} {_sec(r['solve_s']):>8}")
    return "\n".join(lines)


def _sec(v) -> str:
    return f"{v:.2f} s"


def run_demo(size: str = "medium", model: str = "recommended", out=".", progress: bool = True,
             threads: int | None = None, n: int | None = None, write: bool = True) -> DemoResult:
    """Solve the specimen with local P1 FE, plain LPS and ``model``; write the figure,
    the VTU and the JSON file into ``out`` (overwriting the demo's own files).

    Parameters
    ----------
    size
        A key of :data:`SIZES` (``"small"``: 6 cells per unit length, ``"medium"``: 12,
        ``"large"``: 18); ``n`` overrides it.
    model
        A key of :data:`MODELS` (default ``"recommended"``).
    out
        The output folder (``nlfem-demo.png``, ``nlfem-demo.vtu``, ``nlfem-demo.json``).
    progress
        A tqdm bar over the steps (and the assembly's own bars).
    write
        False: compute only (no files).
    """
    from tqdm.auto import tqdm

    from ..core.assembly import assemble
    from ..core.options import Options
    from ..fe import local_stiffness

    if size not in SIZES and n is None:
        raise ValueError(f"unknown demo size {size!r}; choose one of {', '.join(SIZES)}")
    if model not in MODELS:
        raise ValueError(f"unknown demo model {model!r}; choose one of {', '.join(MODELS)}")
    out = Path(out)
    if write and out.exists() and not out.is_dir():
        raise ValueError(f"output folder {out} is a file")
    n = SIZES[size] if n is None else n
    times = {}
    steps = ["mesh", "local FE", "plain LPS assembly", f"{model}: forms", "solves",
             *(["figure and files"] if write else [])]
    bar = tqdm(total=len(steps), desc="nlfem demo", disable=not progress, unit="step")

    def step(key):
        bar.set_postfix_str(key)
        return time.perf_counter()

    try:
        t = step("mesh")
        sp = specimen(n)
        times["mesh"] = time.perf_counter() - t
        bar.update()

        t = step("local FE")
        K_loc = local_stiffness(sp.basis, sp.lam, sp.mu)
        t_asm_loc = time.perf_counter() - t
        u_loc, info_loc = solve_model(sp, K_loc, True, local=True)
        times["local"] = time.perf_counter() - t
        bar.update()

        t = step("plain LPS assembly")
        K = assemble(sp.basis, sp.model, options=Options(threads=threads, progress=progress))
        t_plain = time.perf_counter() - t
        bar.update()

        t = step(f"{model}: forms")
        A, symmetric = nonlocal_matrix(sp, model, K, progress=progress, threads=threads)
        t_model = time.perf_counter() - t
        bar.update()

        t = step("solves")
        u_plain, info_plain = solve_model(sp, K, True)
        u_model, info_model = solve_model(sp, A, symmetric)
        times["solves"] = time.perf_counter() - t
        bar.update()

        specs = sp.mesh
        summary = {
            "title": "nlfem demo: a stiff sphere in a soft cube with free faces, pressed on top",
            "model": model,
            "specimen": {
                "n": sp.n, "h": sp.h, "delta": sp.delta, "delta_over_h": sp.delta / sp.h,
                "tetrahedra": int(specs.t.shape[1]), "vertices": int(specs.p.shape[1]),
                "dofs": int(sp.basis.N), "prescribed": int(sp.D.size),
                "sphere_radius": RADIUS, "center": list(CENTER),
                "E": {"matrix": E_MATRIX, "inclusion": E_INCLUSION}, "nu": NU,
                "traction_top": list(TRACTION),
                "curvature_radius_of_gamma": float(sp.gamma.curvature_radius()),
                "region_elements": {k: int(v.size) for k, v in sp.regions.items()},
                "regions": dict(REGIONS),
            },
            "models": {
                "local": {"label": LOCAL_LABEL, "symmetric": True, "solver": "direct",
                          "iterations": 0, "assembly_s": t_asm_loc,
                          "solve_s": info_loc["time"], "nnz": int(K_loc.nnz),
                          "differences": {k: 0.0 for k in REGIONS}},
                "plain": {"label": PLAIN_LABEL, "call": _call("plain"), "symmetric": True,
                          "solver": info_plain["method"],
                          "iterations": int(info_plain.get("iterations") or 0),
                          "assembly_s": t_plain, "solve_s": info_plain["time"],
                          "nnz": int(K.nnz),
                          "differences": differences(sp, u_plain, u_loc)},
                model: {"label": MODELS[model][0], "call": _call(model),
                        "symmetric": bool(symmetric), "solver": info_model["method"],
                        "iterations": int(info_model.get("iterations") or 0),
                        "assembly_s": t_plain + t_model, "forms_s": t_model,
                        "solve_s": info_model["time"], "nnz": int(A.nnz),
                        "differences": differences(sp, u_model, u_loc)},
            },
        }
        summary["table"] = _table(sp, summary)
        summary["pick"] = pick_line(summary)
        fields = {"local": u_loc, "plain": u_plain, model: u_model}
        files = []
        if write:
            t = step("figure and files")
            files = _write(sp, summary, fields, out)
            times["files"] = time.perf_counter() - t
            bar.update()
        summary["times"] = times
        if write:
            from .io import write_summary

            write_summary(out / f"{STEM}.json", summary)
    finally:
        bar.close()
    return DemoResult(sp, model, fields, summary, files)


def _write(sp: Specimen, summary: dict, fields: dict, out: Path) -> list:
    from .io import vertex_values, write_results

    out.mkdir(parents=True, exist_ok=True)
    model = summary["model"]
    png = make_figure(sp, fields, summary, out / f"{STEM}.png")
    pd = {f"u_{k.replace('-', '_')}": vertex_values(sp.basis, u) for k, u in fields.items()}
    for k in ("plain", model):
        pd[f"{k}_minus_local"] = vertex_values(sp.basis, fields[k] - fields["local"])
    ne = sp.mesh.t.shape[1]
    cd = {"material_id": np.zeros(ne, dtype=np.int64)}
    cd["material_id"][sp.mesh.subdomains["inclusion"]] = 1
    for k in ("band", "faces"):
        flag = np.zeros(ne, dtype=np.int64)
        flag[sp.regions[k]] = 1
        cd[f"region_{k}"] = flag
    vtu = write_results(out / f"{STEM}.vtu", sp.mesh, pd, cd)
    return [png, vtu, out / f"{STEM}.json"]


# --------------------------------------------------------------------------- the figure
def _slice_geometry(mesh, axis: int = 1, level: float = 0.5):
    """The section of ``mesh`` by the plane ``x[axis] = level``: ``(points2d, triangles,
    ia, ib, s)``, each section point on the edge ``(ia, ib)`` at ``x_ia + s (x_ib − x_ia)``."""
    d = mesh.p[axis] - level
    d = np.where(np.abs(d) < 1e-12, 1e-12, d)          # no vertex exactly on the plane
    edges = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
    other = [k for k in range(3) if k != axis]
    t = mesh.t
    cut = np.flatnonzero((d[t].min(axis=0) < 0) & (d[t].max(axis=0) > 0))
    pts, ias, ibs, ss, tris = [], [], [], [], []
    npts = 0
    for e in cut:
        ia = np.array([t[a, e] for a, b in edges if d[t[a, e]] * d[t[b, e]] < 0])
        ib = np.array([t[b, e] for a, b in edges if d[t[a, e]] * d[t[b, e]] < 0])
        s = d[ia] / (d[ia] - d[ib])
        poly = mesh.p[other][:, ia] + s * (mesh.p[other][:, ib] - mesh.p[other][:, ia])
        c = poly.mean(axis=1)
        order = np.argsort(np.arctan2(poly[1] - c[1], poly[0] - c[0]))
        pts.append(poly[:, order].T)
        ias.append(ia[order])
        ibs.append(ib[order])
        ss.append(s[order])
        tris += [(npts, npts + k, npts + k + 1) for k in range(1, len(ia) - 1)]
        npts += len(ia)
    return (np.vstack(pts), np.array(tris), np.concatenate(ias), np.concatenate(ibs),
            np.concatenate(ss))


def plane_slice(mesh, values, axis: int = 1, level: float = 0.5):
    """The exact P1 restriction of vertex ``values`` to the plane ``x[axis] = level``.

    Every tetrahedron cut by the plane contributes its section (a triangle or a
    quadrilateral, split in two); returns ``(points2d, triangles, vals)`` for
    :class:`matplotlib.tri.Triangulation`.
    """
    pts, tris, ia, ib, s = _slice_geometry(mesh, axis, level)
    values = np.asarray(values)
    return pts, tris, values[ia] + s * (values[ib] - values[ia])


def make_figure(sp: Specimen, fields: dict, summary: dict, path) -> Path:
    """The slice y = 0.5: |u| of local FE, plain LPS and the model (one colour scale),
    |u − u_local| of both nonlocal models (one colour scale), and a bar chart of the
    relative differences per region."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.tri as mtri

    model = summary["model"]
    keys = ["local", "plain", model]
    labels = [summary["models"][k]["label"] for k in keys]
    nd = sp.basis.nodal_dofs
    mags = {k: np.linalg.norm(fields[k][nd], axis=0) for k in keys}
    diffs = {k: np.linalg.norm((fields[k] - fields["local"])[nd], axis=0) for k in keys[1:]}
    pts, tris, ia, ib, s = _slice_geometry(sp.mesh)
    tri = mtri.Triangulation(pts[:, 0], pts[:, 1], tris)
    sl = {k: v[ia] + s * (v[ib] - v[ia])
          for k, v in {**mags, **{f"d_{k}": v for k, v in diffs.items()}}.items()}
    fig, axes = plt.subplots(2, 3, figsize=(12.5, 7.6))
    fig.subplots_adjust(left=0.05, right=0.97, bottom=0.07, top=0.92, wspace=0.35, hspace=0.3)
    vmax = max(sl[k].max() for k in keys)
    dmax = max(sl[f"d_{k}"].max() for k in keys[1:]) or 1.0

    def decorate(ax):
        ax.add_patch(plt.Circle(CENTER[::2], RADIUS, fill=False, color="w", lw=1.0, ls="--"))
        ax.axhline(0.0, color="w", lw=0.8, ls=":")
        ax.set_aspect("equal")
        ax.set_xlabel("x")
        ax.set_ylabel("z")

    for ax, k, lab in zip(axes[0], keys, labels):
        cs = ax.tricontourf(tri, sl[k], levels=np.linspace(0, vmax, 21), cmap="viridis")
        decorate(ax)
        ax.set_title(f"|u|: {lab}", fontsize=9)
        fig.colorbar(cs, ax=ax, shrink=0.8, format="%.3f")
    for ax, k in zip(axes[1][:2], keys[1:]):
        cs = ax.tricontourf(tri, sl[f"d_{k}"], levels=np.linspace(0, dmax, 21), cmap="magma")
        decorate(ax)
        ax.set_title(f"|u − u_local|: {summary['models'][k]['label']}", fontsize=9)
        fig.colorbar(cs, ax=ax, shrink=0.8, format="%.4f")
    ax = axes[1][2]
    xs = np.arange(len(REGIONS))
    for j, k in enumerate(keys[1:]):
        d = summary["models"][k]["differences"]
        ax.bar(xs + (j - 0.5) * 0.38, [100 * d[r] for r in REGIONS], 0.36,
               label=summary["models"][k]["label"], color=("tab:red", "tab:blue")[j])
    ax.set_xticks(xs, [SHORT[r] for r in REGIONS], fontsize=8)
    ax.set_ylabel("relative L² difference to local P1 FE [%]")
    top = max(100 * v for k in keys[1:] for v in summary["models"][k]["differences"].values())
    ax.set_ylim(0, 1.35 * top)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title("where the models differ from local FE", fontsize=9)
    s = summary["specimen"]
    fig.suptitle(f"slice y = 0.5 of the demo specimen (h = {s['h']:.3g}, δ = {s['delta']:.3g}; "
                 "sphere dashed, clamped slab below the dotted line)", fontsize=10)
    path = Path(path)
    from .io import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- the cube (0.2)
def demo_scene(n: int = 8, delta_over_h: float = 1.0, element: str = "P1",
               strategy: str = "rays", jitter: float = 0.2):
    """The scene of the cube demo (``nlfem demo --case cube``): a unit cube, ``n`` cells
    per side, cubic manufactured solution.

    The mesh is padded by the constraint layer (``pad = "auto"``), so every dof
    of the cube itself is free, and its interior vertices are moved by up to
    ``jitter · h`` so that the comparison does not profit from a uniform grid.
    """
    from .scene import parse_scene

    return parse_scene({
        "title": "nlfem demo: homogeneous cube, cubic manufactured solution",
        "mesh": {"generator": "box", "n": n, "pad": "auto", "jitter": jitter,
                 "element": element},
        "materials": {"all": {"E": 1.0, "nu": 0.25}},
        "horizon": {"delta_over_h": delta_over_h},
        "constraints": {"layer": 2.0},
        "load": {"solution": "cubic"},
        "quadrature": {"strategy": strategy},
        "output": {"name": "nlfem-demo", "formats": ["vtu"]},
    })


def run_cube(n: int = 8, delta_over_h: float = 1.0, element: str = "P1",
             strategy: str = "rays", jitter: float = 0.2, out=".", progress: bool = True):
    """Solve :func:`demo_scene` (nonlocal and local); returns the :class:`nlfem.app.run`
    result (summary and files)."""
    from .run import run

    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ValueError(f"--n: must be a positive integer, got {n}")
    if not delta_over_h > 0:
        raise ValueError(f"--delta-over-h: must be > 0, got {delta_over_h}")
    return run(demo_scene(n, delta_over_h, element, strategy, jitter), out_dir=out,
               progress=progress)
