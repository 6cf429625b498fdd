"""Interface-model study: consistency (manufactured cubic) and the bimaterial bar.

Writes ``docs/interfaces.md`` (tables) and PNG plots under ``docs/img/``.

    python benchmarks/interface_study.py            # full run (~10 min on 2 cores)
    python benchmarks/interface_study.py --quick    # a minute or two
    python benchmarks/interface_study.py --part consistency|bar

Variants: ``plain`` (the core LPS form), ``AG w=δ`` and ``AG w=2δ`` (the paper's
interface model, eqs. interface_model, L*, L_Gamma, band half-width δ as published
or 2δ).  The natural condition (eq. natural) has no separate discrete reading:
see docs/interfaces.md.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time

import numpy as np
import skfem

import nlfem
from nlfem.fe import interpolate
from nlfem.interface import band_elements, interface_load, interface_matrix, side_materials
from nlfem.loads import layer_dofs
from nlfem.manufactured import cubic_field
from nlfem.norms import l2_error, linf_error
from nlfem.solve import solve

ROOT = pathlib.Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"
START = "<!-- results:start -->"
END = "<!-- results:end -->"


def lame(E, nu):
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


def basis_of(mesh, deg=1):
    E = skfem.ElementTetP1() if deg == 1 else skfem.ElementTetP2()
    return skfem.Basis(mesh, skfem.ElementVector(E))


# --------------------------------------------------------------------------- consistency
def consistency(ns=(4, 8), delta=0.25, lam=2.0, mu=1.0, seed=1):
    """Homogeneous cube, plane Γ: x = 0.5, cubic u, b = −L* u in closed form (issue 4, Must show 1).

    ``L* u = N u + 1_{Γ_δ}(L1 u + ¼ Ld' u + L2 u)`` with ``L1 u = −μ/2 (Δu + 2∇div u)``,
    ``Ld' u = (λ−μ)∇div u``, ``L2 u = 5/4 μ (n·Δu) n`` (exact for cubics with the
    2δ-ball inside).  The load is tested everywhere (inhomogeneous interface condition
    ``L* u = −b`` on Γ_δ); u prescribed on every dof reaching into the outer 2δ layer.
    """
    u = cubic_field(seed)
    n = np.array([1.0, 0.0, 0.0])
    plane = nlfem.Plane(n, (0.5, 0.0, 0.0))
    model = nlfem.LPS(delta, lam, mu)

    def Lstar(x):
        Lap, GD = u.laplacian()(x), u.grad_div()(x)
        Nu = mu * Lap + (lam + mu) * GD
        nn = n.reshape((3,) + (1,) * (x.ndim - 1))
        LG = -mu / 2 * (Lap + 2 * GD) + 0.25 * (lam - mu) * GD + 1.25 * mu * (Lap * nn).sum(0) * nn
        return Nu + np.where(plane.in_band(x, delta)[None], LG, 0.0)

    rows = []
    for nb in ns:
        h = 1.0 / nb
        k = int(round(2 * delta / h))
        g = np.linspace(-k * h, 1 + k * h, nb + 2 * k + 1)
        mesh = skfem.MeshTet.init_tensor(g, g, g)
        basis = basis_of(mesh)
        t0 = time.perf_counter()
        K = nlfem.assemble(basis, model, interface=nlfem.Interface(plane, "alali-gunzburger"))
        ta = time.perf_counter() - t0
        F = interface_load(basis, lambda x: -Lstar(x), variant="plain", intorder=6)
        D = layer_dofs(basis, 2 * delta)
        uh, info = solve(K, F, D, interpolate(basis, u), method="direct", symmetric=False)
        K0 = nlfem.assemble(basis, model)
        F0 = interface_load(basis, lambda x: -(mu * u.laplacian()(x)
                                               + (lam + mu) * u.grad_div()(x)), variant="plain",
                            intorder=6)
        u0, _ = solve(K0, F0, D, interpolate(basis, u), method="direct")
        rows.append(dict(n=nb, h=h, dofs=basis.N, free=info["free_dofs"],
                         l2=l2_error(basis, uh, u), linf=linf_error(basis, uh, u),
                         l2_plain=l2_error(basis, u0, u), res=info["residual"],
                         t_assemble=ta, t_solve=info["time"]))
        print("consistency", rows[-1], flush=True)
    for a, b in zip(rows, rows[1:]):
        b["rate"] = np.log(a["l2"] / b["l2"]) / np.log(a["h"] / b["h"])
    return rows


# --------------------------------------------------------------------------- bimaterial bar
def bar_case(delta, contrast, ratio=2, length=1.2, width_factor=6, nu_minus=0.45, nu_plus=0.2,
             variants=("plain", "AG w=δ", "AG w=2δ"), profile=False):
    """Bar [−L/2, L/2] × [0, wδ]², Γ: x = 0, μ₋ = 1, μ₊ = contrast; exact piecewise-linear u."""
    h = delta / ratio
    W = width_factor * delta
    nx = int(round(length / h))
    ny = int(round(W / h))
    gx = np.linspace(-length / 2, length / 2, nx + 1)
    gy = np.linspace(0, W, ny + 1)
    mesh = skfem.MeshTet.init_tensor(gx, gy, gy)
    plane = nlfem.Plane((1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    lm, mm = lame(2 * (1 + nu_minus) * 1.0, nu_minus)
    lp, mp = lame(2 * (1 + nu_plus) * contrast, nu_plus)
    lam, mu = side_materials(mesh, plane, plus=(lp, mp), minus=(lm, mm))
    model = nlfem.LPS(delta, lam, mu)
    # exact local solution: continuous u, continuous traction σ e1 = (1, 0.5, 0)
    a_p, a_m = 1.0 / (lp + 2 * mp), 1.0 / (lm + 2 * mm)
    s_p, s_m = 0.5 / mp, 0.5 / mm

    def exact(x):
        X = x[0]
        ux = np.where(X >= 0, a_p * X, a_m * X)
        uy = np.where(X >= 0, s_p * X, s_m * X)
        return np.stack([ux, uy, 0 * X])

    basis = basis_of(mesh)
    D = layer_dofs(basis, 2 * delta)
    uI = interpolate(basis, exact)
    t0 = time.perf_counter()
    K0 = nlfem.assemble(basis, model)
    t_core = time.perf_counter() - t0
    band = band_elements(mesh, plane, delta)
    ref_l2 = l2_error(basis, 0 * uI, exact)
    ref_inf = np.abs(uI).max()
    out = []
    for var in variants:
        t0 = time.perf_counter()
        if var == "plain":
            K, wv = K0, None
        else:
            wv = delta if var == "AG w=δ" else 2 * delta
            K = (K0 + interface_matrix(basis, model, plane, halfwidth=wv)).tocsr()
        t_if = time.perf_counter() - t0
        F = np.zeros(basis.N)        # b = 0; interface_load(b=0) is zero as well
        uh, info = solve(K, F, D, uI, method="direct", symmetric=(var == "plain"))
        free = np.setdiff1d(np.arange(basis.N), D)
        its = _gmres_iterations(K, F, D, uI, free)
        r_ex = K @ uI - F
        row = dict(delta=delta, contrast=contrast, variant=var, dofs=basis.N, free=int(free.size),
                   l2=l2_error(basis, uh, exact) / ref_l2,
                   linf=linf_error(basis, uh, exact) / ref_inf,
                   l2_band=l2_error(basis, uh, exact, elements=band) / ref_l2,
                   linf_band=linf_error(basis, uh, exact, elements=band) / ref_inf,
                   res=info["residual"],
                   res_exact=float(np.linalg.norm(r_ex[free]) / np.linalg.norm((K @ uI)[D])),
                   gmres_its=its, t_core=t_core, t_interface=t_if, t_solve=info["time"])
        if profile:
            xs = np.linspace(-length / 2, length / 2, 401)
            pts = np.stack([xs, np.full_like(xs, W / 2), np.full_like(xs, W / 2)])
            row["profile"] = (xs.tolist(), _probe(basis, uh, pts).tolist(),
                              exact(pts)[0].tolist())
        out.append(row)
        print("bar", {k: v for k, v in row.items() if k != "profile"}, flush=True)
    return out


def _gmres_iterations(K, F, D, x0, free, tol=1e-10):
    """GMRES(100) + ILU on the condensed system; iterations to ``tol`` (−1: no convergence)."""
    import scipy.sparse.linalg as spla

    A = K[free][:, free].tocsc()
    rhs = F[free] - K[free][:, D] @ x0[D]
    try:
        ilu = spla.spilu(A, drop_tol=1e-4, fill_factor=10)
    except RuntimeError:
        return -1
    M = spla.LinearOperator(A.shape, ilu.solve)
    count = [0]
    _, flag = spla.gmres(A, rhs, rtol=tol, M=M, restart=100, maxiter=20,
                         callback=lambda _: count.__setitem__(0, count[0] + 1),
                         callback_type="pr_norm")
    return count[0] if flag == 0 else -1


def _probe(basis, uh, pts):
    """u_x of the FE field at points (3, K)."""
    probes = basis.probes(pts)
    return (probes @ uh).reshape(-1, 3)[:, 0] if probes.shape[0] == 3 * pts.shape[1] else \
        np.array([np.nan] * pts.shape[1])


# --------------------------------------------------------------------------- report
def write_report(cons, bar, args, elapsed):
    lines = []
    P = lines.append
    P("<!-- generated by benchmarks/interface_study.py; edit the script, not this block -->")
    P("## Measured results")
    P("")
    P(f"Command: `python benchmarks/interface_study.py {' '.join(args)}`".rstrip() + f" "
      f"({elapsed:.0f} s).")
    P("")
    if cons:
        P("### Consistency (manufactured cubic, homogeneous, plane Γ, variant alali-gunzburger)")
        P("")
        P("| n | h | dofs | free | L² error | rate | L∞ error | L² error plain LPS (b = −N u) | "
          "solver residual | assembly s |")
        P("|---|---|---|---|---|---|---|---|---|---|")
        for r in cons:
            P(f"| {r['n']} | {r['h']:.4g} | {r['dofs']} | {r['free']} | {r['l2']:.3e} | "
              f"{r.get('rate', float('nan')):.2f} | {r['linf']:.3e} | {r['l2_plain']:.3e} | "
              f"{r['res']:.1e} | {r['t_assemble']:.1f} |")
        P("")
    if bar:
        P("### Bimaterial bar (exact local solution piecewise linear, b = 0)")
        P("")
        P("Errors relative to $\\|u\\|_{L^2(\\hat\\Omega)}$ and $\\max |u|$; `res_exact` = "
          "$\\|(K^* I u - F)_{\\mathrm{free}}\\| / \\|(K^* I u)_{\\mathrm{constrained}}\\|$ (how far the exact local solution is from satisfying the discrete "
          "nonlocal model); `res` = relative residual of the direct solve; `gmres` = GMRES(100)+ILU "
          "iterations to 1e-10.")
        P("")
        P("| μ₊/μ₋ | δ | variant | dofs | L² | L∞ | L² in $\\Gamma_\\delta$ | L∞ in $\\Gamma_\\delta$ | res_exact | res | gmres | "
          "t_core s | t_iface s | t_solve s |")
        P("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
        for r in bar:
            P(f"| {r['contrast']:g} | {r['delta']:g} | {r['variant']} | {r['dofs']} | {r['l2']:.3e} | "
              f"{r['linf']:.3e} | {r['l2_band']:.3e} | {r['linf_band']:.3e} | {r['res_exact']:.2e} | "
              f"{r['res']:.1e} | {r['gmres_its']} | {r['t_core']:.1f} | {r['t_interface']:.1f} | "
              f"{r['t_solve']:.1f} |")
        P("")
        P("![error vs delta](img/interface_error_vs_delta.png)")
        P("")
        P("![profiles](img/interface_profiles.png)")
        P("")
    return "\n".join(lines)


def plots(bar):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    IMG.mkdir(parents=True, exist_ok=True)
    contrasts = sorted({r["contrast"] for r in bar})
    variants = list(dict.fromkeys(r["variant"] for r in bar))
    fig, axs = plt.subplots(1, len(contrasts), figsize=(4.2 * len(contrasts), 3.6), squeeze=False)
    for ax, c in zip(axs[0], contrasts):
        for v in variants:
            rs = sorted([r for r in bar if r["contrast"] == c and r["variant"] == v],
                        key=lambda r: r["delta"])
            ax.loglog([r["delta"] for r in rs], [r["linf"] for r in rs], "o-", label=v)
        ax.set_title(f"μ₊/μ₋ = {c:g}")
        ax.set_xlabel("δ")
        ax.set_ylabel("relative L∞ error")
        ax.grid(True, which="both", alpha=0.3)
    axs[0][0].legend()
    fig.tight_layout()
    fig.savefig(IMG / "interface_error_vs_delta.png", dpi=110)
    plt.close(fig)
    prof = [r for r in bar if "profile" in r]
    if prof:
        fig, ax = plt.subplots(figsize=(6.5, 4))
        done = False
        for r in prof:
            xs, uh, ue = (np.array(a) for a in r["profile"])
            ax.plot(xs, uh - ue, label=f"{r['variant']}")
            done = True
        if done:
            ax.set_xlabel("x (Γ at x = 0)")
            ax.set_ylabel("u_x − u_x,exact on the bar axis")
            ax.set_title(f"μ₊/μ₋ = {prof[0]['contrast']:g}, δ = {prof[0]['delta']:g}")
            ax.axvspan(-prof[0]["delta"], prof[0]["delta"], color="0.9")
            ax.legend()
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(IMG / "interface_profiles.png", dpi=110)
        plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small run (δ ∈ {0.2, 0.1}, contrast 10)")
    ap.add_argument("--part", choices=("all", "consistency", "bar"), default="all")
    ap.add_argument("--doc", default=str(ROOT / "docs" / "interfaces.md"),
                    help="markdown page whose results block is replaced")
    ap.add_argument("--json", default=None, help="also write the raw numbers here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    cons, bar = [], []
    if args.part in ("all", "consistency"):
        cons = consistency(ns=(4,) if args.quick else (4, 8))
    if args.part in ("all", "bar"):
        deltas = (0.2, 0.1) if args.quick else (0.2, 0.1, 0.05)
        contrasts = (10,) if args.quick else (2, 10, 100)
        for c in contrasts:
            for d in deltas:
                bar += bar_case(d, c, profile=(d == 0.1 and c == 10))
        plots(bar)
    elapsed = time.perf_counter() - t0
    text = write_report(cons, bar, (argv if argv is not None else sys.argv[1:]), elapsed)
    doc = pathlib.Path(args.doc)
    page = doc.read_text() if doc.exists() else f"# Material interfaces\n\n{START}\n{END}\n"
    if START in page and END in page:
        page = page[:page.index(START) + len(START)] + "\n" + text + "\n" + page[page.index(END):]
    else:
        page = page + f"\n{START}\n{text}\n{END}\n"
    doc.write_text(page)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(
            {"consistency": cons, "bar": [{k: v for k, v in r.items() if k != "profile"}
                                          for r in bar]}, indent=1, default=float))
    print(text)


if __name__ == "__main__":
    main()
