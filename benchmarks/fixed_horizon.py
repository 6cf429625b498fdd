"""Judged on a nonlocal answer: a fixed-horizon study with an exact nonlocal solution (issue 25 §3).

Every accuracy check of a speed change so far compared with local elasticity (the patch
test's cubic u, the sphere's radial solution), where the nonlocal operator equals the local
one and the quadrature barely matters.  Here the exact answer is nonlocal:

* **field**: two plane waves ``u(x) = Σ_j a_j sin(k_j·x + φ_j)`` of wavelength 2.5 δ
  (:data:`WAVES`: directions off the mesh axes, amplitudes with longitudinal and transverse
  parts), homogeneous λ = 4, μ = 1 (ν = 0.4: the dilatation form carries much of the
  longitudinal stiffness);
* **load**: ``b = −L u`` in closed form.  A plane wave is an eigenfunction of the
  whole-space LPS operator, ``L [a sin(k·x + φ)] = M(k) a sin(k·x + φ)`` with the symbol
  (:func:`symbol`; ``w = 1/|ξ|²``, ``x = |k| δ``, ``k̂ = k/|k|``, ``c = λ − μ``)

      M(k) = 90 μ / (δ³ |k|) [(J(x) − x/3) I − (3 J(x) − Si(x)) k̂⊗k̂] − c g(k)² k̂⊗k̂,
      J(x) = Si(x)/2 + cos x/(2x) − sin x/(2x²)   (= ∫₀ˣ j₁(s)/s ds),
      g(k) = 9 (Si(x) − sin x) / (δ³ |k|²)          (θ_u = g k̂·a cos(k·x + φ)),

  which tends to the Navier symbol ``−μ|k|² I − (λ+μ) k⊗k`` as δ → 0; checked against
  :func:`nlfem.pointwise.evaluate` (``L``) at points (:func:`check_symbol`, stored in the
  JSON).  At this wavelength the local symbol is 12–40 % stiffer.  ``F_i = ∫ b·φ_i`` is
  integrated with a degree-8 rule on the body elements (:data:`LOAD_ORDER`); the floor this
  leaves is measured against a degree-12 rule at every size (column "load floor");
* **geometry**: body ``B = [0, 2δ]³`` (δ = 0.5), mesh = B plus a collar of width 2δ
  (``MeshTet.init_tensor`` of ``[−2δ, 4δ]³``, h = δ / (δ/h), every vertex off the outer
  boundary and off ∂B jittered by up to 0.2 h); every dof outside the open body prescribed
  to the nodal interpolant of u, so that the exact nonlocal solution on B is u itself (a
  free test function's dilatation reaches δ out of B, its θ another δ);
* **matrix**: only the rows of the free dofs, ``nlfem.core.assembly.lps_matrix(..., rows=free,
  elements=outer)`` with ``outer`` the elements within δ of the free dofs' supports
  (``nlfem.core.mesh.outer_elements_for``, as the splice coupling does); 2 threads;
* **error**: relative L² error ``‖u_h − u‖ / ‖u‖`` on the body elements (degree-8 rule),
  and the largest nodal error on the free dofs relative to ``max |u|``;
* **methods**: the ray rule with the default (4×8 product rule), fewer (3×6) and more (6×12)
  directions, the Lebedev rules of degree 7 and 5 (26 and 14 rays), the indicator rule, P2
  with its default rule, and local P1 FE (scikit-fem elasticity on the body, same ``b``, u on
  ∂B): the answer of the other model, whose error to the nonlocal solution shows how far
  local elasticity is from it;
* **time**: assembly (``outer_elements_for`` + ``lps_matrix``) + solve
  (``nlfem.solve.solve``, ``method="auto"``), by the rule of ``benchmarks/timing.py``: every
  (method, size) in fresh processes (:data:`METHODS` says how many; they run in passes over
  the whole plan, sizes grouped), the JIT warmed up on a tiny mesh first, then the best of 2
  (assembly + solve) calls; local FE warm (one call discarded, best of 3).  Tables show the
  spread over the processes, and the CPU time of the best call (less sensitive to other load
  on a shared machine).  The full study takes about 21 min on 2 shared cores.

    python benchmarks/fixed_horizon.py                 # run the study, print, write the JSON
    python benchmarks/fixed_horizon.py --write         # and the docs block and figure
    python benchmarks/fixed_horizon.py --write-only    # docs from the stored JSON
    python benchmarks/fixed_horizon.py --quick         # δ/h = 2 only, one process, no files
    python benchmarks/fixed_horizon.py --methods NAME… # rerun some methods, keep the others
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
JSON = HERE / "fixed_horizon.json"
DOC = HERE.parent / "docs" / "performance.md"
FIGURE = HERE.parent / "docs" / "img" / "fixed_horizon.png"
BEGIN, END = "<!-- fixed-horizon:begin -->", "<!-- fixed-horizon:end -->"
HEADING = "Judged on a nonlocal answer"
COMMAND = "python benchmarks/fixed_horizon.py --write"

DELTA = 0.5
BODY = 2 * DELTA                     # body B = [0, BODY]³; collar of width 2δ around it
LAM, MU = 4.0, 1.0
WAVELENGTH = 2.5 * DELTA
#: (direction of k, amplitude a, phase φ) of each plane wave; |k| = 2π / WAVELENGTH
WAVES = (((1.0, 0.6, -0.3), (0.8, 0.5, -0.2), 0.3),
         ((-0.4, 0.3, 1.0), (0.3, -0.9, 0.4), 1.1))
JITTER, SEED = 0.2, 0
LOAD_ORDER, CHECK_ORDER = 8, 9          # scikit-fem's tetrahedron rules stop at 9
THREADS = 2
CALLS = 2                            # nonlocal: best of 2 after the JIT warm-up
LOCAL_CALLS = 3                      # local: one discarded, best of 3

#: name: (degree, quadrature keywords (None: local P1 FE), {δ/h: fresh processes})
METHODS = {
    "rays 4×8 (default)": (1, {}, {2: 2, 3: 2, 4: 2, 5: 1}),
    "rays 3×6": (1, {"directions": (3, 6)}, {2: 2, 3: 2, 4: 2}),
    "rays 6×12": (1, {"directions": (6, 12)}, {2: 2, 3: 2, 4: 1}),
    "Lebedev 7 (26 rays)": (1, {"directions": ("lebedev", 7)}, {2: 2, 3: 2, 4: 2}),
    "Lebedev 5 (14 rays)": (1, {"directions": ("lebedev", 5)}, {2: 2, 3: 2, 4: 2}),
    "indicator": (1, {"strategy": "indicator"}, {2: 2, 2.5: 2, 3: 1}),      # δ/h = 4: > 10 GiB
    "P2 (default rule)": (2, {}, {1: 2, 1.5: 2, 2: 1}),
    "local P1 FE": (1, None, {2: 2, 3: 2, 4: 2, 5: 2, 6: 2, 8: 2, 12: 1}),
}
LOCAL = "local P1 FE"


# --------------------------------------------------------------------------- the exact answer
def symbol(k, delta: float, lam: float, mu: float) -> np.ndarray:
    """The 3×3 symbol ``M(k)`` of the whole-space LPS operator (homogeneous λ, μ, w = 1/|ξ|²):
    ``L [a sin(k·x + φ)] = (M(k) a) sin(k·x + φ)`` (and the same for cos)."""
    from scipy.special import sici
    k = np.asarray(k, dtype=float)
    kap = float(np.linalg.norm(k))
    kh, x = k / kap, kap * delta
    si = sici(x)[0]
    J = si / 2 + np.cos(x) / (2 * x) - np.sin(x) / (2 * x * x)
    g = 9.0 * (si - np.sin(x)) / (delta ** 3 * kap ** 2)
    P = np.outer(kh, kh)
    S = 90.0 * mu / (delta ** 3 * kap) * ((J - x / 3) * np.eye(3) - (3 * J - si) * P)
    return S - (lam - mu) * g ** 2 * P


def navier_symbol(k, lam: float, mu: float) -> np.ndarray:
    """The local (Navier) symbol ``−μ|k|² I − (λ+μ) k⊗k``."""
    k = np.asarray(k, dtype=float)
    return -mu * (k @ k) * np.eye(3) - (lam + mu) * np.outer(k, k)


def waves(delta: float = DELTA):
    """``[(k, a, φ)]`` of :data:`WAVES` with ``|k| = 2π / (2.5 δ)``."""
    kap = 2 * np.pi / (WAVELENGTH / DELTA * delta)
    return [(kap * np.asarray(d, float) / np.linalg.norm(d), np.asarray(a, float), float(p))
            for d, a, p in WAVES]


def _sum_of_waves(terms):
    def f(x):
        x = np.asarray(x, dtype=float)
        out = np.zeros_like(x)
        for k, c, p in terms:
            out += c.reshape((3,) + (1,) * (x.ndim - 1)) * np.sin(np.tensordot(k, x, 1) + p)
        return out
    return f


def field(delta: float = DELTA, lam: float = LAM, mu: float = MU):
    """``(u, b, Lu)``: the field, the load ``b = −L u`` and ``L u`` (vectorised callables,
    points (3, ...) → values (3, ...)), from the closed-form symbol."""
    w = waves(delta)
    u = _sum_of_waves(w)
    Lu = _sum_of_waves([(k, symbol(k, delta, lam, mu) @ a, p) for k, a, p in w])
    return u, (lambda x: -Lu(x)), Lu


def check_symbol(points: int = 3, rtol: float = 1e-9, seed: int = 1) -> dict:
    """``L u`` of the closed form against :func:`nlfem.pointwise.evaluate` at random points of
    the body: the largest difference relative to ``max |L u|``."""
    import warnings

    import nlfem
    from nlfem.pointwise import evaluate
    u, _, Lu = field()
    X = np.random.default_rng(seed).uniform(0, BODY, size=(3, points))
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = evaluate(u, X, nlfem.LPS(DELTA, LAM, MU), operators=("L",), rtol=rtol)["L"]
    ref = Lu(X)
    return dict(points=points, rtol=rtol, seconds=time.perf_counter() - t0,
                rel_diff=float(np.abs(got - ref).max() / np.abs(ref).max()),
                warnings=[str(c.message) for c in caught])


# --------------------------------------------------------------------------- the discrete problem
def mesh(ratio: float, body_only: bool = False):
    """Body ``[0, 2δ]³`` plus a 2δ collar, ``h = δ / ratio`` (``2·ratio`` cells across the body),
    vertices off the outer boundary and off ∂B jittered by up to ``JITTER·h``: the offset of a
    vertex is drawn (seeded) per vertex of the whole grid, so ``body_only=True`` (the body's
    cells alone) has the same vertices as the body of the whole mesh."""
    import skfem
    nb = int(round(2 * ratio))
    if abs(nb - 2 * ratio) > 1e-9:
        raise ValueError(f"δ/h = {ratio}: 2·δ/h must be an integer (cells across the body)")
    h = BODY / nb
    n = 3 * nb                                          # cells per side of body + collar
    lo = -nb * h
    g = np.linspace(0.0, BODY, nb + 1) if body_only else lo + h * np.arange(n + 1)
    m = skfem.MeshTet.init_tensor(g, g, g)
    i = np.rint((m.p - lo) / h).astype(np.int64)        # grid indices of the vertices
    offsets = np.random.default_rng(SEED).uniform(-1, 1, size=(3, n + 1, n + 1, n + 1))
    outer = ((i == 0) | (i == n)).any(axis=0)
    on_b = ((i >= nb) & (i <= 2 * nb)).all(axis=0) & ((i == nb) | (i == 2 * nb)).any(axis=0)
    move = ~(outer | on_b)
    p = lo + h * i.astype(float)
    p[:, move] += JITTER * h * offsets[:, i[0, move], i[1, move], i[2, move]]
    return skfem.MeshTet(p, m.t)


class Problem:
    """Mesh, bases, free dofs, prescribed values and load of one size.

    ``local``: the body alone (``mesh(ratio, body_only=True)``: the same vertices), for local
    FE with u prescribed on ∂B; otherwise body + collar, u prescribed outside the open body.
    """

    def __init__(self, ratio: float, degree: int = 1, local: bool = False,
                 load_order: int = LOAD_ORDER):
        import skfem
        from nlfem.fe import interpolate
        from nlfem.loads import body_force
        self.ratio, self.degree = float(ratio), int(degree)
        self.h = DELTA / ratio
        m = mesh(ratio, body_only=local)
        c = m.p[:, m.t].mean(axis=1)
        self.mesh = m
        self.body = np.flatnonzero(((c > 0) & (c < BODY)).all(axis=0))
        E = skfem.ElementTetP1() if degree == 1 else skfem.ElementTetP2()
        self.element = skfem.ElementVector(E)
        self.basis = skfem.Basis(m, self.element)
        X = self.basis.doflocs[:, ::3]
        tol = 1e-9 * self.h
        self.free = np.flatnonzero(((X > tol) & (X < BODY - tol)).all(axis=0))   # scalar dofs
        self.free_vec = (3 * self.free[:, None] + np.arange(3)).ravel()
        self.D = np.setdiff1d(np.arange(self.basis.N), self.free_vec)
        self.u, self.b, _ = field()
        self.x = interpolate(self.basis, self.u)
        self.F = self.load(load_order)

    def body_basis(self, order: int):
        """The same space, quadrature of degree ``order`` on the body elements only (they hold
        the supports of the free dofs: the load and the error)."""
        import skfem
        return skfem.Basis(self.mesh, self.element, intorder=order, elements=self.body)

    def load(self, order: int) -> np.ndarray:
        """``F_i = ∫_B b·φ_i``, a degree-``order`` rule (zero on the collar's own dofs)."""
        from nlfem.loads import body_force
        return body_force(self.body_basis(order), self.b)

    def outer(self, quad) -> np.ndarray:
        """The outer elements whose rays reach the free rows (within δ of their supports)."""
        from nlfem.core.dofs import element_degree, scalar_dofs
        from nlfem.core.mesh import outer_elements_for
        from nlfem.core.quadrature import outer_points
        is_row = np.zeros(self.basis.N // 3, dtype=bool)
        is_row[self.free] = True
        support = is_row[scalar_dofs(self.basis)].any(axis=1)
        X = outer_points(self.mesh, quad.resolved(element_degree(self.basis))[0])[0]
        return outer_elements_for(self.mesh, support, DELTA, X)

    def nonlocal_rows(self, quad, lam: float = LAM, mu: float = MU, threads: int = THREADS):
        """The free rows of the LPS matrix (the other rows empty)."""
        import nlfem
        from nlfem.core.assembly import lps_matrix
        return lps_matrix(self.basis, nlfem.LPS(DELTA, lam, mu), quad, self.outer(quad),
                          nlfem.Options(threads=threads), rows=self.free)

    def local_matrix(self, lam: float = LAM, mu: float = MU):
        """Local elasticity (``nlfem.fe.local_stiffness``: scikit-fem's form, closed form
        for P1) on this mesh (the body for ``local=True``)."""
        from nlfem.fe import local_stiffness
        return local_stiffness(self.basis, lam, mu)

    def solve(self, K, F=None):
        """``(u_h, info)``: the free dofs from ``K_FF u_F = F_F − K_FD x_D``."""
        from nlfem.solve import solve
        return solve(K, self.F if F is None else F, self.D, self.x, method="auto")

    def _l2(self, vh, exact, order: int) -> float:
        """``‖v_h − exact‖`` in L² on the body (``exact`` None: ``‖v_h‖``)."""
        bb = self.body_basis(order)
        v = np.asarray(bb.interpolate(vh))                     # (3, nbody, nq)
        if exact is not None:
            v = v - exact(np.asarray(bb.global_coordinates()))
        return float(np.sqrt(((v ** 2).sum(axis=0) * bb.dx).sum()))

    def norm(self, vh, order: int = LOAD_ORDER) -> float:
        """``‖v_h‖ / ‖u‖`` in L² on the body."""
        return self._l2(vh, None, order) / self._l2(np.zeros(self.basis.N), self.u, order)

    def errors(self, uh, order: int = LOAD_ORDER) -> dict:
        """Relative L² error on the body (degree-``order`` rule) and the largest nodal error on
        the free dofs relative to ``max |u|`` there."""
        e = self._l2(uh, self.u, order) / self._l2(np.zeros(self.basis.N), self.u, order)
        nod = np.abs(uh - self.x)[self.free_vec].max() / np.abs(self.x[self.free_vec]).max()
        return dict(err=float(e), nodal=float(nod))


def _peak_mib() -> float:
    """This process's resident-set high-water mark (``VmHWM``: starts afresh at ``exec``,
    unlike ``ru_maxrss``, which a child started by ``subprocess`` inherits from its parent)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def code_fingerprint() -> str:
    """A hash of the nlfem sources this process imports (every row must show the same)."""
    import hashlib

    import nlfem
    root = Path(nlfem.__file__).resolve().parent
    h = hashlib.sha1()
    for p in sorted(root.rglob("*.py")):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def quadrature(kw: dict):
    import nlfem
    return nlfem.Quadrature(**kw)


def one(spec: dict) -> dict:
    """One (method, δ/h) in this process: warm-up, the timed calls, errors, floors."""
    import timing
    name, ratio = spec["method"], float(spec["ratio"])
    degree, kw, _ = METHODS[name]
    local = kw is None
    load_avg = os.getloadavg()[0]
    t0 = time.perf_counter()
    prob = Problem(ratio, degree, local=local)
    out = dict(method=name, ratio=ratio, h=prob.h, degree=degree,
               tets=int(prob.mesh.t.shape[1]), body_tets=int(prob.body.size),
               dofs=int(prob.basis.N), free=int(prob.free_vec.size),
               t_setup=time.perf_counter() - t0, load_average_start=load_avg)
    if local:
        assemble, warm, calls = prob.local_matrix, 1, LOCAL_CALLS
    else:
        quad = quadrature(kw)
        timing.jit_warmup(degree, quad, THREADS, LAM, MU)
        assemble, warm, calls = (lambda: prob.nonlocal_rows(quad)), 0, CALLS
        out["outer"] = int(prob.outer(quad).size)

    def call():
        t, c = time.perf_counter(), time.process_time()
        K = assemble()
        ta = time.perf_counter() - t
        uh, info = prob.solve(K)
        return ta, time.perf_counter() - t - ta, K, uh, info, time.process_time() - c

    for _ in range(warm):
        call()                                      # discarded (first-call costs)
    best, walls = None, []
    for _ in range(calls):
        res = call()
        walls.append([res[0], res[1], res[5]])
        if best is None or res[0] + res[1] < best[0] + best[1]:
            best = res
        res = None
    t_asm, t_solve, K, uh, info, cpu = best
    out.update(t_asm=t_asm, t_solve=t_solve, t_total=t_asm + t_solve, t_cpu=cpu, calls=walls,
               nnz=int(K.nnz), solver=info.get("method"),
               iterations=int(info.get("iterations", 0)), **prob.errors(uh))
    if spec.get("run", 0) == 0:                     # floors, untimed, first process only
        u9, _ = prob.solve(K, prob.load(CHECK_ORDER))
        out["load_floor"] = prob.norm(uh - u9)        # ‖u_h(F₈) − u_h(F₉)‖ / ‖u‖
        out["err_check_order"] = prob.errors(uh, CHECK_ORDER)["err"]
    out["peak_mib"] = _peak_mib()
    out["load_average"] = os.getloadavg()[0]
    out["code"] = code_fingerprint()
    return out



# --------------------------------------------------------------------------- the study
def plan(methods=None, quick=False):
    """``[(method, δ/h, processes)]`` in the order they run: by size (P2 at δ/h with the
    dofs of P1 at 2 δ/h), the methods of one size next to each other in time."""
    out = []
    for name in methods or METHODS:
        sizes = METHODS[name][2]
        for ratio, procs in sizes.items():
            if quick and ratio != min(sizes):
                continue
            out.append((name, float(ratio), 1 if quick else int(procs)))
    order = list(METHODS)
    return sorted(out, key=lambda t: (t[1] * METHODS[t[0]][0], order.index(t[0])))


def run_all(methods=None, quick=False, save=None, rows=None):
    """Every (method, δ/h) of the plan in fresh processes; the combined rows.

    The processes of a row run in passes over the whole plan (pass 0: every row once, pass 1:
    the rows with 2 processes again), so that a change of the machine's load between two
    rows shows in each row's spread instead of in the comparison of two methods."""
    import timing
    todo = plan(methods, quick)
    rows = list(rows or [])
    got = {(n, r): [] for n, r, _ in todo}
    secs = {key: 0.0 for key in got}
    for k in range(max((p for *_, p in todo), default=0)):
        for name, ratio, procs in todo:
            if k >= procs:
                continue
            t0 = time.perf_counter()
            try:
                run = timing.fresh_runs(str(Path(__file__)),
                                        dict(method=name, ratio=ratio, run=k), processes=1,
                                        flag="--one")[0]
            except RuntimeError as exc:
                print(f"{name} δ/h = {ratio:g} (pass {k}) failed: {str(exc)[-600:]}",
                      file=sys.stderr, flush=True)
                continue
            run["process"] = k
            secs[name, ratio] += time.perf_counter() - t0
            runs = got[name, ratio] = got[name, ratio] + [run]
            row = timing.combine(runs, keys=("t_asm", "t_solve", "t_total", "t_cpu"), ratios=())
            row["seconds"] = secs[name, ratio]
            for key in ("err", "nodal"):            # the answer must not depend on the run
                row[key + "_spread"] = max(abs(r[key] - runs[0][key]) for r in runs)
            rows = [r for r in rows if not (r["method"] == name and r["ratio"] == ratio)] + [row]
            print(f"pass {k}: {name:20s} δ/h={ratio:<4g} free={row['free']:>6d} "
                  f"err={row['err']:.4e} nodal={row['nodal']:.3e} asm={_fmt_t(row, 't_asm')} s "
                  f"solve={_fmt_t(row, 't_solve')} s cpu={_fmt_t(row, 't_cpu')} s "
                  f"floor={row.get('load_floor', float('nan')):.1e} peak={row['peak_mib']:.0f} MiB "
                  f"load {run['load_average_start']:.1f} ({time.perf_counter() - t0:.0f} s)",
                  flush=True)
            if save:
                save(rows)
    return rows


def ordered(rows, name):
    """The rows of one method, coarsest first."""
    return sorted((r for r in rows if r["method"] == name), key=lambda r: r["ratio"])


def rates(rows, name) -> list:
    """Observed rates ``log(e_i / e_{i+1}) / log(h_i / h_{i+1})`` between successive sizes
    (None for the coarsest)."""
    rr = ordered(rows, name)
    return [None] + [float(np.log(a["err"] / b["err"]) / np.log(a["h"] / b["h"]))
                     for a, b in zip(rr, rr[1:])]


def time_to_reach(rows, name, target):
    """``(seconds, text)``: assembly + solve time at which the method reaches ``target``
    (log–log interpolation between its sizes; ``"≤ t"`` when its coarsest size already does
    better); ``(None, "–")`` when no size does."""
    rr = ordered(rows, name)
    if not rr:
        return None, "–"
    if rr[0]["err"] <= target:
        return rr[0]["t_total"], f"≤ {rr[0]['t_total']:.2f} s"
    for a, b in zip(rr, rr[1:]):
        if a["err"] >= target >= b["err"] and a["err"] > b["err"]:
            s = np.log(target / a["err"]) / np.log(b["err"] / a["err"])
            t = float(np.exp(np.log(a["t_total"]) + s * np.log(b["t_total"] / a["t_total"])))
            return t, f"{t:.2f} s"
    return None, "–"


TARGETS = (0.15, 0.1, 0.05, 0.03, 0.02, 0.01)


def fastest(rows) -> dict:
    """target → the method that reaches it first (None: none does)."""
    names = [n for n in METHODS if any(r["method"] == n for r in rows)]
    out = {}
    for t in TARGETS:
        ok = {n: v for n in names if (v := time_to_reach(rows, n, t)[0]) is not None}
        out[t] = min(ok, key=ok.get) if ok else None
    return out


def reach_table(rows) -> str:
    names = [n for n in METHODS if any(r["method"] == n for r in rows)]
    L = ["| method | " + " | ".join(f"error {t:g}" for t in TARGETS) + " |",
         "|---|" + "---|" * len(TARGETS)]
    best = fastest(rows)
    for n in names:
        cells = []
        for t in TARGETS:
            s = time_to_reach(rows, n, t)[1]
            cells.append(f"**{s}**" if best[t] == n else s)
        L.append(f"| {n} | " + " | ".join(cells) + " |")
    return "\n".join(L)


def _fmt_t(row, key):
    """The spread of a time over the processes, 3 decimals below 1 s."""
    import timing
    vals = [v for v in timing.runs_of(row, key) if v is not None]
    if not vals:
        return "–"
    return timing.fmt_spread(vals, "{:.3f}" if max(vals) < 1 else "{:.2f}")


def _fmt_rate(q):
    return "–" if q is None else f"{q:.2f}"


def table(rows) -> str:
    L = ["| method | δ/h | h | tets (body) | free dofs | outer elements | nnz(K) | assembly [s] "
         "| solve [s] | assembly + solve [s] | CPU [s] | L² error (rel.) | rate "
         "| max nodal error (rel.) | load floor | peak RSS [MiB] | processes × calls |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n in METHODS:
        for r, q in zip(ordered(rows, n), rates(rows, n)):
            calls = LOCAL_CALLS if n == LOCAL else CALLS
            outer = "–" if r.get("outer") is None else f"{r['outer']:,}"
            floor = "–" if r.get("load_floor") is None else f"{r['load_floor']:.0e}"
            L.append(f"| {n} | {r['ratio']:g} | {r['h']:.4g} | {r['tets']:,} ({r['body_tets']:,}) "
                     f"| {r['free']:,} | {outer} | {r['nnz']:,} "
                     f"| {_fmt_t(r, 't_asm')} | {_fmt_t(r, 't_solve')} | {_fmt_t(r, 't_total')} "
                     f"| {_fmt_t(r, 't_cpu')} "
                     f"| {r['err']:.4e} | {_fmt_rate(q)} | {r['nodal']:.3e} | {floor} "
                     f"| {r['peak_mib']:.0f} | {r['processes']} × {calls} |")
    return "\n".join(L)


def rate_lines(rows) -> list:
    out = []
    for n in METHODS:
        rr = ordered(rows, n)
        if len(rr) < 2:
            continue
        qs = rates(rows, n)[1:]
        pairs = ", ".join(f"{a['ratio']:g}→{b['ratio']:g}: {q:.2f}"
                          for a, b, q in zip(rr, rr[1:], qs))
        out.append(f"{n}: {pairs}")
    return out


def figure(rows, path=FIGURE):
    """Error against wall time (the work–precision diagram), against CPU time, and against h."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    import timing
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(15, 4.8))
    for n in METHODS:
        rr = ordered(rows, n)
        if not rr:
            continue
        ls, mk = ("--", "s") if n == LOCAL else ("-", "o")
        e = np.array([r["err"] for r in rr])
        label = "local P1 FE (the other model's answer)" if n == LOCAL else n
        color = None
        for ax, key in ((a1, "t_total"), (a2, "t_cpu")):
            if any(r.get(key) is None for r in rr):
                continue
            t = np.array([r[key] for r in rr])
            hi = np.array([timing.spread(timing.runs_of(r, key))[1] for r in rr])
            line = ax.errorbar(t, e, xerr=[np.zeros_like(t), hi - t], fmt=mk + ls, ms=4,
                               capsize=2, label=label, color=color)
            color = line[0].get_color()
        a3.loglog([r["h"] for r in rr], e, mk + ls, ms=4, color=color, label=label)
    for ax in (a1, a2):
        ax.set_xscale("log")
        ax.set_yscale("log")
    a1.set_xlabel("assembly + solve, wall [s] (best; bar: spread over processes)")
    a2.set_xlabel("assembly + solve, CPU of both threads [s]")
    a3.set_xlabel("h  (δ = 0.5 fixed)")
    for a in (a1, a2, a3):
        a.set_ylabel("relative L² error to the nonlocal solution (body)")
        a.grid(True, which="both", alpha=0.3)
        a.xaxis.set_minor_formatter(NullFormatter())
    a3.set_xticks([0.5, 0.25, 0.125, 0.0625])
    a3.set_xticklabels(["0.5", "0.25", "0.125", "0.0625"])
    a3.invert_xaxis()
    a1.legend(fontsize=7)
    fig.suptitle("Fixed horizon δ = 0.5, exact nonlocal solution (two plane waves, wavelength "
                 "2.5δ, λ = 4, μ = 1)", fontsize=9)
    fig.tight_layout()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _gap_sentence(rows) -> str:
    loc = ordered(rows, LOCAL)
    dflt = {r["ratio"]: r for r in ordered(rows, "rays 4×8 (default)")}
    if not loc:
        return ""
    parts = []
    for r in loc:
        if r["ratio"] in dflt:
            d = dflt[r["ratio"]]
            parts.append(f"δ/h = {r['ratio']:g}: {r['err']:.3f} against the default rule's "
                         f"{d['err']:.4f} ({r['err'] / d['err']:.1f}×)")
    fin = loc[-1]
    return ("Local P1 FE, solved with the same b, is the answer of the other model: its error to "
            "the nonlocal solution is " + "; ".join(parts) + f", and it levels off at "
            f"{fin['err']:.3f} (h = {fin['h']:.3g}, δ/h = {fin['ratio']:g}): the distance between "
            "the local and the nonlocal answer, which no refinement of local FE removes.")


def block(data: dict) -> str:
    """The generated block (markers included) from the stored results."""
    import timing
    rows = data["rows"]
    chk = data.get("symbol_check") or {}
    loads = [r.get("load_average_start") for r in rows if r.get("load_average_start") is not None]
    floors = [r["load_floor"] for r in rows if r.get("load_floor") is not None]
    worst = max((r["load_floor"] / r["err"] for r in rows if r.get("load_floor") is not None),
                default=0.0)
    la = "" if not loads else f"; load average {min(loads):.1f}–{max(loads):.1f} at the rows' starts"
    how = (f"Body B = [0, 2δ]³, δ = {DELTA:g} fixed, λ = {LAM:g}, μ = {MU:g}; u = two plane waves "
           f"a_j sin(k_j·x + φ_j) of wavelength {WAVELENGTH / DELTA:g}δ (directions off the mesh "
           "axes, longitudinal and transverse parts; `WAVES` in the script), whose exact "
           "nonlocal load b = −L u is closed form: a plane wave is an eigenfunction of the "
           "whole-space LPS operator, L[a sin(k·x+φ)] = M(k) a sin(k·x+φ) with "
           "M(k) = 90μ/(δ³|k|) [(J(x) − x/3) I − (3J(x) − Si(x)) k̂k̂] − (λ−μ) g² k̂k̂, "
           "x = |k|δ, J(x) = Si(x)/2 + cos x/(2x) − sin x/(2x²), g = 9 (Si(x) − sin x)/(δ³|k|²) "
           "(`fixed_horizon.symbol`)")
    if chk:
        how += (f"; it agrees with `nlfem.pointwise.evaluate` (operator `L`, rtol {chk['rtol']:g}) "
                f"at {chk['points']} points of B to {chk['rel_diff']:.0e} of max |L u|")
    gap = [np.linalg.eigvalsh(navier_symbol(k, LAM, MU)) / np.linalg.eigvalsh(symbol(k, DELTA, LAM, MU))
           for k, _, _ in waves()]
    how += (f". At this wavelength the local (Navier) symbol is {min(map(min, gap)) - 1:.0%}–"
            f"{max(map(max, gap)) - 1:.0%} stiffer than M(k) (transverse–longitudinal). "
            "The mesh is B with a 2δ collar (`MeshTet.init_tensor` of [−2δ, 4δ]³, h = δ/(δ/h), "
            f"vertices off the outer boundary and off ∂B jittered by up to {JITTER:g} h); every dof "
            "outside the open body is prescribed to the nodal interpolant of u, so the exact "
            "nonlocal solution on B is u. Only the free rows are assembled "
            "(`lps_matrix(..., rows=free, elements=outer_elements_for(...))`, 2 threads). Load: "
            f"F_i = ∫_B b·φ_i with scikit-fem's degree-{LOAD_ORDER} tetrahedron rule; \"load "
            f"floor\": ‖u_h(F_{LOAD_ORDER}) − u_h(F_{CHECK_ORDER})‖/‖u‖ (degree {CHECK_ORDER}), "
            + (f"{min(floors):.0e}–{max(floors):.0e}, at most {worst:.0e} of its row's error. "
               if floors else "")
            + "Error: relative L² error on the body elements, max nodal error on the free dofs "
            "relative to max |u|; rate: log(e_i/e_{i+1})/log(h_i/h_{i+1}) against the previous "
            "size. Methods: the P1 ray rule with the default 4×8 product rule of directions (32 "
            "rays, exact to degree 7), fewer (3×6: 18 rays, degree 5) and more (6×12), the "
            "Lebedev rules of the same degrees (`directions=(\"lebedev\", 7)`: 26 rays; 5: 14 "
            "rays), the indicator rule, P2 with its default rule (outer degree 4, 8×16 "
            "directions; δ/h = 1, 1.5, 2 give P2 the dofs of P1 at δ/h = 2, 3, 4), and local P1 "
            "FE (`local_stiffness` on the body mesh, u on ∂B, the same b). Time: assembly "
            "(`outer_elements_for` + `lps_matrix`; local: `local_stiffness`) + "
            "`nlfem.solve.solve(method=\"auto\")`. " + timing.caption(processes=2)
            + " Rows too slow for that run in one process (last column); local FE: the best of "
            f"{LOCAL_CALLS} after one discarded call. The processes run in passes over the "
            "whole plan (every row once, then the rows with 2 processes again), so a change of "
            "the machine's load shows in a row's spread rather than between two methods.")
    codes = sorted({r.get("code") for r in rows if r.get("code")})
    how += (" CPU: the process CPU time (both threads) of the same best call, less sensitive "
            "than wall time to other load on the machine.")
    if codes:
        how += (f" Every row ran the same nlfem sources (fingerprint `{codes[0]}`)." if len(codes) == 1
                else f" The rows ran {len(codes)} versions of the nlfem sources ({', '.join(codes)}).")
    L = [BEGIN, f"<!-- generated by benchmarks/fixed_horizon.py; edit the script, not this block -->",
         f"*{data['machine']}, {data['date']}, `{data['command']}` ({study_seconds(data) / 60:.0f} min in all{la}).*",
         "", how, "", "![error to the nonlocal solution against time](img/fixed_horizon.png)", "",
         "Time to reach a relative L² error (log–log interpolation between a method's sizes; "
         "\"≤\": its coarsest size already does better; bold: the fastest; \"–\": no size reached "
         "it):", "", reach_table(rows), "",
         "Fastest to each error: " + "; ".join(f"{t:g}: {n}" for t, n in fastest(rows).items()
                                               if n) + ".", "", _gap_sentence(rows), "",
         "Observed rates in h (between successive sizes): " + "; ".join(rate_lines(rows)) + ".",
         "", table(rows), END]
    return "\n".join(L) + "\n"


def study_seconds(data: dict) -> float:
    """Wall time of the study: every row's processes and the symbol check."""
    chk = data.get("symbol_check") or {}
    return float(sum(r.get("seconds", 0.0) for r in data["rows"]) + chk.get("seconds", 0.0))


def write_docs(data: dict) -> None:
    import docblock
    figure(data["rows"])
    docblock.write(DOC, BEGIN, END, block(data), HEADING)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true", help="δ/h = 2 (P2: 1) only, one process, "
                    "no files")
    ap.add_argument("--methods", nargs="+", default=None, help="a subset of " + ", ".join(METHODS))
    ap.add_argument("--write", action="store_true", help="also the docs block and the figure")
    ap.add_argument("--write-only", action="store_true", help="the docs from the stored JSON")
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(one(json.loads(a.one))))
        return
    if a.write_only:
        data = json.loads(JSON.read_text())
        write_docs(data)
        print("\n".join(rate_lines(data["rows"])))
        return
    import docblock
    t0 = time.perf_counter()
    old = json.loads(JSON.read_text()) if (a.methods and JSON.exists()) else {}
    keep = [r for r in old.get("rows", []) if r["method"] not in (a.methods or ())]
    data = dict(command=COMMAND, machine=docblock.machine(), date=time.strftime("%Y-%m-%d %H:%M"),
                load_average=os.getloadavg()[0], symbol_check=old.get("symbol_check"))
    if not a.quick and (not a.methods or not data["symbol_check"]):
        data["symbol_check"] = check_symbol()
        print(f"closed-form L u against nlfem.pointwise.evaluate: {data['symbol_check']}", flush=True)

    def save(rows):
        data.update(rows=rows, seconds=study_seconds(data | {"rows": rows}))
        tmp = JSON.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(data, indent=1))
        os.replace(tmp, JSON)

    rows = run_all(a.methods, a.quick, None if a.quick else save, keep)
    print("observed rates (log error ratio / log h ratio):")
    print("\n".join(rate_lines(rows)))
    print(f"total {time.perf_counter() - t0:.0f} s")
    if a.write and not a.quick:
        write_docs(data)


if __name__ == "__main__":
    main()
