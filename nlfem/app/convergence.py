"""Convergence studies: a scene solved over a list of horizons (and model variants).

:func:`study` runs :func:`nlfem.app.run.run` once per δ (and per variant, on
one mesh per δ), collects one row per solve with the observed orders
(:func:`rates`), and writes a table (Markdown and CSV, :func:`write_study`) and
a plot (PNG, :func:`plot_study`).
"""
from __future__ import annotations

import csv
import inspect
import math
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from . import meshes
from .accuracy import BAND_WIDTH, band_error, error_band_elements
from .io import atomic_path, check_outputs
from .problem import build_mesh, interface_of, make_basis
from .run import RunResult, run
from .scene import GENERATORS, Scene, SceneError, available_variants

__all__ = ["study", "StudyResult", "study_markdown", "write_study", "plot_study", "rates",
           "scene_for_delta", "study_columns", "check_variants", "COLUMNS"]


def scene_for_delta(scene: Scene, delta: float, refine: bool) -> Scene:
    """The scene of one study point.

    With ``refine`` (``horizon.delta_over_h = r`` on a built-in mesh) the mesh
    is refined so that ``h = δ / r`` (δ and h shrink together); otherwise the
    mesh is kept and only δ changes.  A generator with a cell count ``n``
    (``box``, ``box_interface``) gets ``n = round(min(size) / h)``; one with an
    element size ``h`` (``sphere_inclusion``, ``inclusions``) gets ``h``, and the
    graded ``inclusions`` mesh keeps its grading: ``h_interface`` is scaled by the
    same factor ``h / h_scene`` (``fine_width``, when given, stays absolute: the
    fine shell keeps its width; unset, it follows ``4 h_interface``).  The run
    measures δ as ``r`` times the mesh size of the mesh it gets
    (:func:`nlfem.app.meshes.mesh_size`), so on a graded mesh a row's δ is below
    the δ asked for.
    """
    if not (isinstance(delta, (int, float)) and math.isfinite(delta) and delta > 0):
        raise SceneError(f"--delta: every horizon must be > 0, got {delta!r}")
    if refine:
        r = scene.horizon.delta_over_h
        h = delta / r
        spec = scene.mesh
        kw = spec.kwargs
        if "h" in GENERATORS.get(spec.generator, {}):
            new = {"h": h}
            if kw.get("h_interface") is not None:
                h0 = float(kw.get("h", _default_h(spec.generator)))
                new["h_interface"] = float(kw["h_interface"]) * h / h0
            spec = spec.with_params(**new)
        else:
            size = np.asarray(kw.get("size", 1.0 if spec.generator == "box"
                                     else (2.0, 1.0, 1.0)), dtype=float)
            spec = spec.with_params(n=max(1, int(round(float(np.min(size)) / h))))
        return replace(scene, mesh=spec)
    return replace(scene, horizon=replace(scene.horizon, delta=float(delta), delta_over_h=None))


def _default_h(generator: str) -> float:
    """The generator's default element size ``h`` (its signature's default)."""
    return float(inspect.signature(getattr(meshes, generator)).parameters["h"].default)


def rates(x: Sequence[float], e: Sequence[float], floor: float = 0.0) -> list[float | None]:
    """Observed orders ``log(e_i/e_{i−1}) / log(x_i/x_{i−1})``.

    None for the first row and where either value is at most ``floor`` (e.g.
    differences at round-off level, whose "rate" means nothing).
    """
    out: list[float | None] = [None]
    for i in range(1, len(e)):
        if e[i] > floor and e[i - 1] > floor and e[i] > 0 and e[i - 1] > 0 and x[i] != x[i - 1]:
            out.append(math.log(e[i] / e[i - 1]) / math.log(x[i] / x[i - 1]))
        else:
            out.append(None)
    return out


COLUMNS = ("delta", "h", "delta_over_h", "nelems", "ndofs", "nnz", "err_nonlocal", "rate",
           "err_local", "rate_local", "diff_nonlocal_local", "rate_diff", "t_assemble",
           "t_solve", "iterations")


def study_columns(variants: bool = False, band: bool = False) -> tuple:
    """The columns of a study table: :data:`COLUMNS`, plus ``variant`` (after ``delta``)
    for a study over several variants and ``err_band``, ``rate_band`` (after
    ``rate_diff``) when the scene has an interface."""
    cols = list(COLUMNS)
    if band:
        i = cols.index("rate_diff") + 1
        cols[i:i] = ["err_band", "rate_band"]
    if variants:
        cols.insert(1, "variant")
    return tuple(cols)


@dataclass
class StudyResult:
    """The rows of a convergence study and the files written.

    ``columns`` are the keys of the rows written to the table (see
    :func:`study_columns`); ``variants`` the model variants compared (None: the
    scene's own variant, no ``variant`` column).
    """

    scene: Scene
    mode: str
    rows: list
    files: list = field(default_factory=list)
    columns: tuple = COLUMNS
    variants: tuple | None = None


def check_variants(variants) -> tuple:
    """``variants`` as a tuple of names this installation can assemble.

    Raises
    ------
    SceneError
        For a string instead of a list, an empty list, an unknown name (named in
        the message, with the allowed ones) or a name given twice.
    """
    allowed = available_variants()
    if isinstance(variants, (str, bytes)):
        raise SceneError(f"--variants: give a list of variant names, not the string "
                         f"{variants!r}; choose from {', '.join(allowed)}")
    names = tuple(variants)
    if not names:
        raise SceneError(f"--variants: give at least one variant; choose from {', '.join(allowed)}")
    for v in names:
        if not isinstance(v, str) or v not in allowed:
            raise SceneError(f"--variants: unknown variant {v!r}; choose from {', '.join(allowed)}")
        if names.count(v) > 1:
            raise SceneError(f"--variants: {v!r} is given twice")
    return names


def _study_row(res: RunResult) -> dict:
    """The row of one solve (``_norm``: ‖u_local‖, popped for the round-off floor)."""
    s = res.summary
    e = s["errors"]
    exact = "l2_nonlocal_vs_exact" in e
    return {
        "delta": res.delta, "h": res.h, "delta_over_h": res.delta / res.h,
        "nelems": s["mesh"]["nelems"], "ndofs": s["ndofs"], "nnz": s["nnz"],
        "err_nonlocal": (e["l2_nonlocal_vs_exact_free"] if exact
                         else e["l2_nonlocal_minus_local"]),
        "err_local": e["l2_local_vs_exact_free"] if exact else None,
        "diff_nonlocal_local": e["l2_nonlocal_minus_local"],
        "t_assemble": s["times"].get("assemble"), "t_solve": s["times"].get("solve"),
        "iterations": s["solver"]["nonlocal"].get("iterations"),
        "_norm": e["l2_local"],
    }


def study(scene: Scene, deltas: Sequence[float], out_dir=None, progress: bool = True,
          refine: bool | None = None, write: bool = True, force: bool = True,
          variants: Sequence[str] | None = None) -> StudyResult:
    """A convergence study over horizons ``deltas``.

    Parameters
    ----------
    scene
        The scene (its horizon sets how δ and h are tied, see
        :func:`scene_for_delta`).
    deltas
        The horizons, typically decreasing (``--delta 0.2 0.1 0.05``).
    out_dir
        Output folder (default ``scene.output.directory``).
    progress
        Show a progress bar over the study points and the steps of each.
    refine
        Refine the mesh with δ (default: when the scene gives
        ``delta_over_h`` and a built-in mesh).
    write
        Write ``NAME_study.md``, ``NAME_study.csv`` and ``NAME_study.png``.
    force
        Overwrite existing study files (otherwise ``FileExistsError`` before any
        point is solved).
    variants
        Model variants to compare (e.g. ``["plain", "alali-gunzburger",
        "corrected"]``, names from :func:`nlfem.app.scene.available_variants`):
        every δ is solved once per variant on one mesh built per δ, and each
        row gets a ``variant`` column; rates are computed over the rows of each
        variant.  None (default): the scene's ``model.variant``, one row per δ.

    Returns
    -------
    StudyResult
        ``rows`` holds one dict per δ (and variant) with the keys of
        ``result.columns`` (:data:`COLUMNS`, see :func:`study_columns`), in the
        order of ``deltas``, then of ``variants``; ``err_nonlocal`` is measured
        against the exact solution where the scene has one and against the local
        solution otherwise.  When the scene has an interface (``variants`` given
        or ``model.variant`` not "plain"), ``err_band`` is :func:`band_error` on
        the elements with ``|d(centroid)| < 2δ`` (d the signed distance to Γ,
        the facets between the mesh's two subdomains, or all inclusion surfaces of a
        matrix with inclusions, :func:`nlfem.app.meshes.interface_sides`).

    Raises
    ------
    SceneError
        For a bad horizon or variant name, and when a variant other than
        "plain" meets a mesh without exactly two subdomains (before that δ is
        solved).
    """
    from tqdm.auto import tqdm

    if not deltas:
        raise SceneError("--delta: give at least one horizon")
    for d in deltas:
        if not (isinstance(d, (int, float)) and math.isfinite(d) and d > 0):
            raise SceneError(f"--delta: every horizon must be > 0, got {d!r}")
    names = check_variants(variants) if variants is not None else (scene.model.variant,)
    band = variants is not None or scene.model.variant != "plain"
    can_refine = scene.horizon.delta_over_h is not None and scene.mesh.generator is not None
    if refine is None:
        refine = can_refine
    if refine and not can_refine:
        raise SceneError("study: refining the mesh with delta needs horizon.delta_over_h and a "
                         "built-in mesh generator")
    if write:
        out = Path(out_dir if out_dir is not None else scene.output.directory)
        stem = f"{scene.output.name}_study"
        check_outputs([out / f"{stem}.{ext}" for ext in ("md", "csv", "png")], force)
    interface_variant = next((v for v in names if v != "plain"), None)
    rows, row_variant = [], []
    with tqdm(total=len(deltas) * len(names), desc="study", disable=not progress,
              file=sys.stderr) as bar:
        for d in deltas:
            sc = scene_for_delta(scene, d, refine)
            mesh = build_mesh(sc)                    # one mesh per δ, shared by the variants
            gamma = None
            if interface_variant is not None:   # the one-line error before any solve
                gamma = interface_of(interface_variant, mesh)
            elif band and len(mesh.subdomains or {}) >= 2:
                try:                             # two subdomains, or a matrix with inclusions
                    gamma = interface_of("plain", mesh)
                except SceneError:               # no one Γ (e.g. three layers): no band error
                    gamma = None
            eb = elems = None
            for v in names:
                bar.set_postfix_str(f"delta={d:g}" + (f", {v}" if variants is not None else ""))
                sv = sc if v == sc.model.variant else replace(
                    sc, model=replace(sc.model, variant=v))
                res = run(sv, progress=False, write=False, mesh=mesh)
                row = _study_row(res)
                if variants is not None:
                    row["variant"] = v
                if band:
                    if gamma is not None and elems is None:
                        el = sc.mesh.element
                        eb = make_basis(mesh, el, intorder=6 if el == "P2" else 4)
                        elems = error_band_elements(gamma, mesh, res.delta)
                    row["err_band"] = band_error(res, elems, eb) if gamma is not None else None
                rows.append(row)
                row_variant.append(v)
                bar.update()
    floor = 1e-10 * max(r.pop("_norm") for r in rows)   # round-off level
    keys = [("err_nonlocal", "rate", floor), ("err_local", "rate_local", floor),
            ("diff_nonlocal_local", "rate_diff", floor)]
    if band:
        keys.append(("err_band", "rate_band", 1e-10))      # a relative error
    for v in names:                                          # rates per variant
        grp = [r for r, rv in zip(rows, row_variant) if rv == v]
        x = [r["delta"] for r in grp]
        for key, rkey, fl in keys:
            vals = [r[key] for r in grp]
            rr = rates(x, vals, fl) if all(val is not None for val in vals) else [None] * len(grp)
            for r, val in zip(grp, rr):
                r[rkey] = val
    mode = "h proportional to delta" if refine else "fixed mesh"
    result = StudyResult(scene=scene, mode=mode, rows=rows,
                         columns=study_columns(variants is not None, band),
                         variants=None if variants is None else names)
    if write:
        out = Path(out_dir if out_dir is not None else scene.output.directory)
        result.files = write_study(result, out)
    return result


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, float):
        if v == 0 or 1e-3 <= abs(v) < 1e4:
            return f"{v:.4g}"
        return f"{v:.3e}"
    return str(v)


def study_markdown(result: StudyResult) -> str:
    """The study table as Markdown."""
    exact = result.scene.load.solution is not None
    title = result.scene.title or result.scene.output.name
    cols = result.columns
    header = (f"Mode: {result.mode}; element {result.scene.mesh.element}; strategy "
              f"{result.scene.quadrature.strategy}; err_nonlocal is the L2 error against "
              + ("the exact solution on the elements away from the constraint layer"
                 if exact else "the local FE solution") + ".")
    if "variant" in cols:
        header += (f" Variants: {', '.join(result.variants)}; one row per delta and variant "
                   "(in the order of the horizons, then of the variants), the same mesh for "
                   "every variant of a delta; rates over the rows of each variant.")
    if "err_band" in cols:
        ref = "the exact solution" if exact else "the local FE solution on the same mesh"
        header += (" err_band = ||u_nonlocal - u_ref||_L2(B) / ||u_ref||_L2(B), relative to the "
                   f"same norm of u_ref = {ref}, on the band B of the elements whose centroid "
                   f"has |d| < {BAND_WIDTH:g} delta (d the signed distance to the interface "
                   "between the two subdomains, or to every inclusion surface of a matrix "
                   "with inclusions); rate_band is its observed order.")
    lines = [f"# Convergence study: {title}", "", header, "",
             "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in result.rows:
        lines.append("| " + " | ".join(_fmt(r.get(c)) for c in cols) + " |")
    return "\n".join(lines) + "\n"


def write_study(result: StudyResult, out_dir) -> list[Path]:
    """Write ``NAME_study.md``, ``NAME_study.csv`` and ``NAME_study.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"{result.scene.output.name}_study"
    md = out / f"{stem}.md"
    with atomic_path(md) as tmp:
        tmp.write_text(study_markdown(result))
    cs = out / f"{stem}.csv"
    with atomic_path(cs) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(result.columns)
        for r in result.rows:
            w.writerow(["" if r.get(c) is None else r.get(c) for c in result.columns])
    png = out / f"{stem}.png"
    with atomic_path(png) as tmp:
        plot_study(result, tmp)
    return [md, cs, png]


def plot_study(result: StudyResult, path) -> Path:
    """Errors against δ (log-log, one line per variant), the band error (when the
    table has ``err_band``) and assembly/solve time against δ, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result.rows
    multi = "variant" in result.columns
    has_band = "err_band" in result.columns
    if multi:
        groups = [(v, [r for r in rows if r["variant"] == v]) for v in result.variants]
    else:
        groups = [(None, rows)]
    exact = result.scene.load.solution is not None
    if has_band:
        fig, (ax1, ax3, ax2) = plt.subplots(1, 3, figsize=(13, 3.6))
    else:
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.6))
    nan = lambda vals: [np.nan if v is None else v for v in vals]  # noqa: E731
    style = lambda i: {"color": f"C{i}"} if multi else {}  # noqa: E731  (a colour per variant)
    for i, (v, rs) in enumerate(groups):
        d = [r["delta"] for r in rs]
        ax1.loglog(d, [r["err_nonlocal"] for r in rs], "o-", **style(i),
                   label=v if multi else ("nonlocal vs exact" if exact else "nonlocal vs local"))
        if has_band:
            ax3.loglog(d, nan([r["err_band"] for r in rs]), "o-", **style(i),
                       label=v or "nonlocal")
    rs = groups[0][1]
    d = [r["delta"] for r in rs]
    if exact:
        ax1.loglog(d, [r["err_local"] for r in rs], "s--", label="local vs exact",
                   **({"color": "k"} if multi else {}))
    if len(d) > 1 and rs[0]["err_nonlocal"] > 0:
        ref = [rs[0]["err_nonlocal"] * (x / d[0]) ** 2 for x in d]
        ax1.loglog(d, ref, ":", color="gray", label="slope 2")
    ax1.set_xlabel("horizon δ")
    ax1.set_ylabel("L² error")
    ax1.set_title(f"errors ({result.mode})", fontsize=9)
    ax1.legend(fontsize=8)
    ax1.grid(True, which="both", alpha=0.3)
    if has_band:
        ax3.set_xlabel("horizon δ")
        ax3.set_ylabel("relative L² error")
        ax3.set_title(f"band |d| < {BAND_WIDTH:g}δ vs "
                      + ("exact" if exact else "local"), fontsize=9)
        ax3.legend(fontsize=8)
        ax3.grid(True, which="both", alpha=0.3)
    for i, (v, rs) in enumerate(groups):
        d = [r["delta"] for r in rs]
        ta = [r["t_assemble"] or 0.0 for r in rs]
        ts = [r["t_solve"] or 0.0 for r in rs]
        tag = f" ({v})" if multi else ""
        ax2.loglog(d, [max(t, 1e-4) for t in ta], "o-", label="assembly" + tag, **style(i))
        ax2.loglog(d, [max(t, 1e-4) for t in ts], "s--", label="solve" + tag, **style(i))
    ax2.set_xlabel("horizon δ")
    ax2.set_ylabel("time [s]")
    ax2.legend(fontsize=8)
    ax2.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)
