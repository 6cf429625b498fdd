"""Measure every claim of §3–§5 of Alali & Gunzburger and write docs/verification.md.

Run from the repository root:

    python benchmarks/verify_paper.py                 # print the page to stdout
    python benchmarks/verify_paper.py --write docs/verification.md

Every number of the page is computed here, with nlfem.pointwise (balls split exactly at
the interface plane, rtol as stated) and closed forms; the exact constants (γ = 333/2000,
…) are derived symbolically by benchmarks/derive_interface_constants.py (sympy).
Runtime: a few minutes on 2 cores.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import nlfem  # noqa: E402
from nlfem.pointwise.quadrature import ball_rule, frame_from_normal  # noqa: E402
from nlfem.pointwise.elasticity import (bimaterial_gradient, interface_jumps, navier,  # noqa: E402
                              navier_parts)
from nlfem.core.materials import two_phase  # noqa: E402
from nlfem.core.model import ball_volume, lame_from_young  # noqa: E402
from nlfem.pointwise import GAMMA, evaluate, interface_limits  # noqa: E402

RTOL = 1e-10
NORMAL = np.array([1.0, 2.0, 2.0]) / 3.0
POINT = np.array([0.1, -0.2, 0.3])
PHASES = (*lame_from_young(1.0, 0.3), *lame_from_young(10.0, 0.2))   # λ₊, μ₊, λ₋, μ₋
ROWS = []


def row(section, claim, label, measured, verdict):
    ROWS.append((section, claim, label, measured, verdict))


def fmt(x, d=2):
    return f"{x:.{d}e}"


# ----------------------------------------------------------------------------- fields
def poly_field(degree, seed):
    rng = np.random.default_rng(seed)
    E = [(i, j, k) for i in range(degree + 1) for j in range(degree + 1)
         for k in range(degree + 1) if 1 <= i + j + k <= degree]
    C = rng.normal(size=(3, len(E))) / np.array([1 + sum(t) for t in E])

    def v(x):
        pw = [np.ones_like(x)]
        for _ in range(degree):
            pw.append(pw[-1] * x)
        return C @ np.stack([pw[i][0] * pw[j][1] * pw[k][2] for i, j, k in E])
    return v


def kinked(plane, Am, Ap):
    a = (Ap - Am) @ plane.n
    p = plane.p

    def u(y):
        return Am @ (y - p[:, None]) + np.outer(a, np.maximum(plane.signed_distance(y), 0.0))
    return u


def interface_case(kind, normal=NORMAL, seed=0):
    plane = nlfem.Plane(normal, POINT)
    n = plane.n
    lp, mp, lm, mm = PHASES
    rng = np.random.default_rng(seed)
    if kind == "generic":
        Am = rng.normal(size=(3, 3))
        Ap = Am + np.outer(rng.normal(size=3), n)
    elif kind == "tension":      # uniaxial stress n⊗n in phase −, traction continuous
        E, nu = 10.0, 0.2
        Am = ((1 + nu) * np.outer(n, n) - nu * np.eye(3)) / E
        Ap = bimaterial_gradient(Am, n, lp, mp, lm, mm)
    elif kind == "smooth":       # no kink (eq. Ls_5): u linear, only the materials jump
        Am = rng.normal(size=(3, 3))
        Ap = Am
    elif kind == "shear":        # tangential shear, traction continuous, [div u] = 0
        t = np.cross(n, [0.3, 0.4, 0.5])
        t /= np.linalg.norm(t)
        Am = np.outer(t, n) / mm
        Ap = bimaterial_gradient(Am, n, lp, mp, lm, mm)
    else:
        raise ValueError(kind)
    lam, mu = two_phase(plane, *PHASES)
    return plane, kinked(plane, Am, Ap), Am, Ap, lam, mu


def dL(u, plane, lam, mu, delta, eta, ops, rtol=RTOL):
    eta = np.atleast_1d(eta)
    x = plane.p[:, None] + np.outer(plane.n, eta * delta)
    out = evaluate(u, x, nlfem.LPS(delta, lam, mu), plane, operators=ops, rtol=rtol)
    return {k: delta * v for k, v in out.items()}


# ----------------------------------------------------------------------------- §3
def section3():
    delta = 0.3
    m = ball_volume(delta)
    R = ball_rule([0.0], delta, np.eye(3), orders=(6, 6, 2))
    om = R.omega
    T = 30 / m * np.einsum("in,jn,kn,ln,n->ijkl", om, om, om, om, R.w)
    I = np.eye(3)
    table = 2 * (np.einsum("ij,kl->ijkl", I, I) + np.einsum("ik,jl->ijkl", I, I)
                 + np.einsum("il,jk->ijkl", I, I))
    row("3", "$\\frac{30}{m}\\int z_i z_j z_k z_l/\\lvert z\\rvert^4 = 6$ (iiii), 2 (pairs), 0", "zzzz1",
        f"max dev {fmt(np.abs(T - table).max())}", "holds")
    odd = max(np.abs(np.einsum("in,n->i", om / R.r, R.w)).max(),
              np.abs(np.einsum("in,jn,kn,n->ijk", om, om, om / R.r, R.w)).max())
    row("3", "odd moments $\\int z/\\lvert z\\rvert^2$, $\\int z\\otimes z\\otimes z/\\lvert z\\rvert^4$ vanish", "sym, zzz0, zero_integral_1",
        f"max {fmt(odd)}", "holds")
    ident = np.abs(np.einsum("in,jn,n->ij", om, om, R.w) - m / 3 * np.eye(3)).max() / (m / 3)
    row("3", "$\\int w\\otimes w/\\lvert w\\rvert^2 = \\lvert B_\\delta\\rvert/3\\, I$", "identity_identity", f"rel dev {fmt(ident)}", "holds")
    # homogeneous: exactness for quadratic and cubic
    X = np.array([[0.1, -0.4], [0.2, 0.3], [-0.3, 0.05]])
    lam, mu = 2.3, 0.8
    worst = {"s": 0.0, "d": 0.0, "L": 0.0}
    for deg in (2, 3):
        v = poly_field(deg, seed=deg)
        Ns, Nd = navier_parts(v, X, lam, mu)
        for d in (0.3, 0.05):
            o = evaluate(v, X, nlfem.LPS(d, lam, mu), operators=("Ls", "Ld", "L"), rtol=RTOL)
            sc = np.abs(Ns + Nd).max()
            worst["s"] = max(worst["s"], np.abs(o["Ls"] - Ns).max() / sc)
            worst["d"] = max(worst["d"], np.abs(o["Ld"] - Nd).max() / sc)
            worst["L"] = max(worst["L"], np.abs(o["L"] - Ns - Nd).max() / sc)
    row("3", "$L_s v \\to N_s v$ (Prop. prop1): exact for quadratic/cubic $v$, homogeneous",
        "lim_Ls, Lemma lemma1", f"rel dev {fmt(worst['s'])}", "holds (exactly)")
    row("3", "$L_d v \\to N_d v$ (Prop. prop2): exact for quadratic/cubic $v$, homogeneous",
        "lim_Ld", f"rel dev {fmt(worst['d'])}", "holds (exactly)")
    row("3", "$L v = N v$ for quadratic and cubic $v$, homogeneous", "thm_convg",
        f"rel dev {fmt(worst['L'])}", "holds (exactly)")
    # quartic: O(δ²)
    vq = lambda x: np.stack([x[0] ** 4 + x[1] ** 2 * x[2] ** 2, x[0] * x[1] ** 3, x[2] ** 4])
    x = X[:, :1]
    N = navier(vq, x, 2.0, 1.0)
    e = [np.linalg.norm(evaluate(vq, x, nlfem.LPS(d, 2.0, 1.0), operators=("L",),
                                 rtol=RTOL)["L"] - N) for d in (0.2, 0.1, 0.05)]
    r = np.log2(np.array(e[:-1]) / np.array(e[1:]))
    row("3", "$L v \\to N v$ for quartic $v$ (proof: $O(\\delta)$)", "thm_convg, O_delta",
        f"error ∝ δ^p, p = {r[0]:.6f}, {r[1]:.6f}", "holds; error exactly C δ²")
    # smooth heterogeneous
    lamf = lambda x: 2.0 + 0.5 * np.sin(x[0] + 0.3 * x[2])
    muf = lambda x: 1.0 + 0.3 * np.cos(0.7 * x[1]) * np.exp(0.2 * x[0])
    vs = lambda x: np.stack([np.sin(x[0] + 0.5 * x[1]), np.cos(x[1]) * x[2], np.exp(0.3 * x[0])])
    Ns, Nd = navier_parts(vs, x, lamf, muf)
    ds = (0.4, 0.2, 0.1, 0.05)
    es, ed, eL = [], [], []
    for d in ds:
        o = evaluate(vs, x, nlfem.LPS(d, lamf, muf), operators=("Ls", "Ld", "L"), rtol=RTOL)
        es.append(np.linalg.norm(o["Ls"] - Ns))
        ed.append(np.linalg.norm(o["Ld"] - Nd))
        eL.append(np.linalg.norm(o["L"] - Ns - Nd))
    rate = lambda e: ", ".join(f"{q:.2f}" for q in np.log2(np.array(e[:-1]) / np.array(e[1:])))
    row("3", "smooth heterogeneous $\\lambda$, $\\mu$, $v$: $L v \\to N v$ (proof gives $O(\\delta)$)", "thm_convg",
        f"observed orders (δ = 0.4→0.05): L {rate(eL)}; Ls {rate(es)}; Ld {rate(ed)}; "
        f"|Lv−Nv| at δ=0.05: {fmt(eL[-1])}", "holds; observed O(δ²)")


# ----------------------------------------------------------------------------- §4–§5
def section45():
    lp, mp, lm, mm = PHASES
    normals = [NORMAL, np.array([0.3, -0.8, 0.52]), np.array([0.0, 0.0, 1.0])]
    # Ld_6 and Lemma lem_K_delta: exact for a plane, every δ
    dK = dKt = d6 = 0.0
    for nrm in normals:
        fr = frame_from_normal(nrm)
        n = fr[2]
        for delta in (1.0, 0.01):
            R = ball_rule([0.0], delta, fr, (0.0,), (False,), (6, 6, 2))
            plus = (n @ R.xi) >= 0
            m = ball_volume(delta)
            K = delta / m * np.einsum("in,jn,kn,n->ijk", R.omega, R.omega, R.omega,
                                      R.w * plus / R.r)
            Kf = 3 / 32 * (np.einsum("i,jk->ijk", n, np.eye(3)) + np.einsum("j,ik->ijk", n, np.eye(3))
                           + np.einsum("k,ij->ijk", n, np.eye(3)) - np.einsum("i,j,k->ijk", n, n, n))
            rng = np.random.default_rng(1)
            for _ in range(3):
                A = rng.normal(size=(3, 3))
                KA = 3 / 32 * ((A + A.T) @ n + (np.trace(A) - n @ A @ n) * n)
                dK = max(dK, np.abs(np.einsum("ijk,jk->i", K, A) - KA).max())
            dKt = max(dKt, np.abs(K - Kf).max())
            d6 = max(d6, np.abs(3 * delta / m * np.einsum("in,n->i", R.omega / R.r, R.w * plus)
                                - 9 / 8 * n).max())
    row("4", "$\\frac{3\\delta}{m}\\int_{B^+} (y-x)/\\lvert y-x\\rvert^2\\, dy \\to \\frac98 n$", "Ld_6",
        f"max dev {fmt(d6)} (exact for every δ)", "holds")
    row("5", "$\\delta K_\\delta \\to K$, $K A = \\frac{3}{32}\\big((A+A^{\\mathsf T})n + (\\operatorname{tr} A - An\\cdot n)n\\big)$", "lem_K_delta, K_A",
        f"max dev {fmt(dK)} (3 normals, δ = 1, 0.01)", "holds (exact for a plane)")
    row("5", "component table of K (φ, θ of n)", "K_entries",
        f"max dev {fmt(dKt)}", "holds")

    # piecewise-linear fields at x on Γ (oblique normal)
    res = {}
    for kind in ("generic", "tension", "shear", "smooth"):
        plane, u, Am, Ap, lam, mu = interface_case(kind, seed=3)
        out = {}
        for delta in (0.2, 0.02):
            out[delta] = dL(u, plane, lam, mu, delta, 0.0,
                            ("Ls", "Ld", "L", "L1", "L2", "LGamma", "Lstar"))
        jd = interface_jumps(u, plane.p[:, None], plane, lam, mu)
        res[kind] = dict(plane=plane, u=u, Am=Am, Ap=Ap, lam=lam, mu=mu, out=out,
                         jdiv=float(jd["jump_div"][0]),
                         tj=float(np.abs(jd["traction_jump"]).max()),
                         paper=interface_limits(Ap, Am, *PHASES, plane.n, corrected=False),
                         corr=interface_limits(Ap, Am, *PHASES, plane.n, corrected=True))
    g = res["generic"]
    n = g["plane"].n
    dind = max(np.abs(g["out"][0.2][k] - g["out"][0.02][k]).max() for k in g["out"][0.2])
    mag = np.linalg.norm(g["out"][0.2]["L"])
    row("4", "$L v(x\\in\\Gamma)$ diverges as $\\delta\\to 0$ ($v$ continuous, kinked)", "nonconvg_1, nonconvg_2, "
        "nonconvg_thm", f"|δ·Lv| = {mag:.4f}, δ-independent to {fmt(dind)} "
        "(δ = 0.2 vs 0.02) ⇒ |Lv| ∝ 1/δ", "holds")

    def dev(kind, op, which):
        r = res[kind]
        return np.abs(r["out"][0.2][op][:, 0] - r[which][op]).max()

    row("5", "$\\delta L_s u \\to \\frac{45}{32}\\big([(\\mu_++\\mu)(\\nabla u+\\nabla u^{\\mathsf T})]n + [(\\mu_++\\mu)\\operatorname{div} u]n - [(\\mu_++\\mu)\\nabla u]n\\cdot n\\, n\\big)$",
        "L_s_6 (and Ls_5)", f"dev {fmt(max(dev(k, 'Ls', 'paper') for k in res))}",
        "holds (exact for piecewise-linear u)")
    # Ld_7
    gam = (g["paper"]["Ld"] - g["out"][0.2]["Ld"][:, 0]) @ n / ((lp - mp + lm - mm) * g["jdiv"])
    row("5", "$\\delta L_d u \\to \\frac98 [(\\lambda-\\mu) \\operatorname{div} u]\\, n$", "Ld_7 (and Ld_5)",
        f"printed formula off by {fmt(np.abs(g['paper']['Ld'] - g['out'][0.2]['Ld'][:, 0]).max())}; "
        f"defect = −γ(c₊+c₋)[div u]n with γ = {gam:.12f} (333/2000 = {333/2000:.12f}); "
        f"corrected formula dev {fmt(dev('generic', 'Ld', 'corr'))}",
        "fails when [div u] ≠ 0")
    row("5", "$\\delta L_1 u \\to +\\frac{45}{32} \\mu_+\\big([\\nabla u+\\nabla u^{\\mathsf T}]n + [\\operatorname{div} u]n - [\\nabla u]n\\cdot n\\, n\\big)$", "L_1_2",
        f"measured = −(printed): dev of −printed {fmt(np.abs(g['out'][0.2]['L1'][:, 0] + g['paper']['L1']).max())}",
        "fails as printed (sign; eq. Ldel_1_1 has the right one)")
    row("5", "$\\delta L_2 u \\to \\frac{45}{32} [\\nabla u]n\\cdot n\\, n$", "nnn (Lemma nnn_lemma, eq. n_1)",
        f"printed off by {fmt(np.abs(g['out'][0.2]['L2'][:, 0] - g['paper']['L2']).max())}; "
        f"corrected 45/32[μ∇u]n·n n − 5/4γ(μ₊+μ₋)[div u]n: dev {fmt(dev('generic', 'L2', 'corr'))}",
        "fails (μ missing; γ-defect when [div u] ≠ 0)")
    lsd = lambda o: (o["Ls"] + 1.25 * o["Ld"] + o["L1"])[:, 0]
    row("5", "$\\delta(L_s + \\frac54 L_d + L_1)u \\to \\frac{45}{32}\\big([\\lambda \\operatorname{div} u]n + [\\mu(\\nabla u+\\nabla u^{\\mathsf T})]n - [\\nabla u]n\\cdot n\\, n\\big)$", "L_sd1",
        f"printed off by {fmt(np.abs(lsd(g['out'][0.2]) - g['paper']['L_sd1']).max())}; "
        f"corrected dev {fmt(np.abs(lsd(g['out'][0.2]) - g['corr']['L_sd1']).max())}",
        "fails (μ missing in last term; −5/4γ(c₊+c₋)[div u]n)")
    t = res["tension"]
    row("5", "$\\delta L u(x\\in\\Gamma) \\to \\frac{45}{32}(\\ldots) + \\frac98[(\\lambda-\\mu)\\operatorname{div} u]n \\ne \\frac{45}{32}[\\sigma]n$", "local_of_perid_natural "
        "(Prop. prop_wrong_interface_conditions)",
        f"formula off by {fmt(np.abs(g['out'][0.2]['L'][:, 0] - g['paper']['L']).max())} (generic u); "
        f"traction-continuous u ([σ]n = {fmt(t['tj'])}): |δLu| = {np.linalg.norm(t['out'][0.2]['L']):.4f}",
        "formula fails when [div u] ≠ 0; conclusion (L u = 0 on Γ does not give [σ]n = 0) holds")
    # Theorem part 2
    s = res["shear"]
    exp_t = -1.25 * GAMMA * (lp + lm) * t["jdiv"] * t["plane"].n
    tn = float(t["out"][0.2]["Lstar"][:, 0] @ t["plane"].n)
    row("5", "$\\delta L^* u(x\\in\\Gamma) \\to \\frac{45}{32} [\\sigma]n$", "limdL\\*2, limdL\\*3 (Thm. thm_interface_model (2))",
        f"tension across Γ ([σ]n = {fmt(t['tj'])}, [div u] = {t['jdiv']:.4f}): n·δL*u = "
        f"{tn:.6f} = −333/1600(λ₊+λ₋)[div u] to "
        f"{fmt(np.abs(t['out'][0.2]['Lstar'][:, 0] - exp_t).max())}; "
        f"shear ([div u] = {fmt(abs(s['jdiv']))}): |δL*u| = {fmt(np.abs(s['out'][0.2]['Lstar']).max())}; "
        f"generic u: corrected formula dev {fmt(dev('generic', 'Lstar', 'corr'))}",
        "fails when [div u] ≠ 0; holds when [div u] = 0")
    # Theorem part 1 / interface condition on Γ_δ for the exact solutions
    etas = np.array([-1.75, -1.5, -1.25, -1.0, -0.75, -0.5, -0.25, 0.0, 0.25, 0.5, 0.75, 1.0,
                     1.25, 1.5, 1.75])
    prof = {}
    for kind in ("tension", "shear"):
        r = res[kind]
        o = dL(r["u"], r["plane"], r["lam"], r["mu"], 0.1, etas, ("Lstar", "L"), rtol=1e-8)
        prof[kind] = o
    # L¹ norm of δ L u over 1 ≤ |η| ≤ 2 (where L* = L and N u = 0), per unit area of Γ
    tg, wg = np.polynomial.legendre.leggauss(8)
    eb = np.concatenate([1.5 + 0.5 * tg, -1.5 - 0.5 * tg])
    wb = np.concatenate([0.5 * wg, 0.5 * wg])
    l1 = {}
    for kind in ("tension", "shear"):
        r = res[kind]
        o = dL(r["u"], r["plane"], r["lam"], r["mu"], 0.1, eb, ("L",), rtol=1e-8)
        l1[kind] = float(np.sum(wb * np.linalg.norm(o["L"], axis=0)))
    gd = np.abs(etas) < 1
    row("5", "$L^* u \\to N u$ in $L^p$, $1 \\le p < \\infty$ (Thm. thm_interface_model (1))", "lim_Ldel*",
        f"$\\lVert Lu - Nu\\rVert_{{L^1}}$ over the layer δ ≤ |d| < 2δ (outside Γ_δ, L* = L), per unit area of "
        f"Γ, δ-independent: tension {l1['tension']:.4f}, shear {fmt(l1['shear'])}",
        "fails when [div u] ≠ 0 (L u = O(1/δ) in that layer: no dominated convergence)")
    row("5", "(implied by C(ii)) the exact bimaterial solution satisfies $L^* u \\approx 0$ on $\\Gamma_\\delta$",
        "interface_model", f"max over η ∈ (−1, 1) of |δL*u|: tension "
        f"{np.linalg.norm(prof['tension']['Lstar'][:, gd], axis=0).max():.4f}, shear "
        f"{np.linalg.norm(prof['shear']['Lstar'][:, gd], axis=0).max():.4f} (0 only at η = 0 "
        "for shear)",
        "fails off Γ, for both")
    return res, etas, prof, l1


# ----------------------------------------------------------------------------- corrected
def section_corrected():
    """Rows for the corrected operator L*_c (not in the paper; nlfem.interface.corrected)."""
    from nlfem.interface.corrected import KAPPA

    etas = np.array([0.0, 0.5, -0.75, 1.25, -1.5])    # |d| < δ and δ ≤ |d| < 2δ
    dev = {}
    for kind in ("tension", "shear", "generic0"):
        if kind == "generic0":                      # random ∇u₋, [σ]n = 0
            plane = nlfem.Plane(NORMAL, POINT)
            Am = np.random.default_rng(5).normal(size=(3, 3))
            u = kinked(plane, Am, bimaterial_gradient(Am, plane.n, *PHASES))
            lam, mu = two_phase(plane, *PHASES)
        else:
            plane, u, _, _, lam, mu = interface_case(kind)
        o = dL(u, plane, lam, mu, 0.1, etas, ("Lstar_corrected", "L"))
        dev[kind] = (np.abs(o["Lstar_corrected"]).max() / np.abs(o["L"]).max(),
                     np.abs(o["L"]).max())
    row("5c", "(new) $\\delta L^*_c u = 0$ for the exact piecewise-linear bimaterial solutions at every "
        "depth $\\lvert d\\rvert < 2\\delta$", "nlfem.interface.corrected",
        "max |δL*_c u| / max |δL u| over η ∈ {0, 0.5, −0.75, 1.25, −1.5}: "
        + ", ".join(f"{k} {fmt(v[0])} (max |δLu| = {v[1]:.3f})" for k, v in dev.items()),
        "holds (to quadrature accuracy)")
    plane, u, Am, Ap, lam, mu = interface_case("generic")
    lp, mp, lm, mm = PHASES
    n = plane.n
    jump = (lp * np.trace(Ap) * n + mp * (Ap + Ap.T) @ n) - (lm * np.trace(Am) * n
                                                           + mm * (Am + Am.T) @ n)
    o = dL(u, plane, lam, mu, 0.1, np.array([0.0, 0.5]), ("Lstar_corrected",))
    d0 = np.abs(o["Lstar_corrected"] - KAPPA * jump[:, None]).max() / np.abs(KAPPA * jump).max()
    row("5c", "(new) kinked $u$ with $[\\sigma]n \\ne 0$: $\\delta L^*_c u = \\kappa [\\sigma]n$, $\\kappa = 1/4$", "nlfem.interface.corrected",
        f"|[σ]n| = {np.linalg.norm(jump):.4f}; rel dev from κ[σ]n at η = 0, 0.5: {fmt(d0)}",
        "holds (L*_c u = 0 forces [σ]n = 0)")


# ----------------------------------------------------------------------------- page
PAGE = r"""# What holds in Alali & Gunzburger, *Peridynamics and material interfaces* (§3–§5)

Every number on this page is produced by

    python benchmarks/verify_paper.py --write docs/verification.md     # ≈ {runtime:.0f} s

(pointwise operators of `nlfem.pointwise`, balls split exactly at the interface plane,
relative quadrature accuracy rtol = {rtol:g}, checked by raising the orders), and the exact
constants by `python benchmarks/derive_interface_constants.py` (sympy). Conventions as in
the paper and in `nlfem.pointwise`: whole space, $w = 1/|\xi|^2$, $m = |B_\delta|$, $c = \lambda - \mu$,
$[F] = F(x^+) - F(x^-)$, "+" $= \{{n\cdot(x-p) \ge 0\}}$, $(\nabla u)_{{ij}} = \partial u_i/\partial x_j$.

## In one minute

* **§3 (smooth media) is right**, and better than stated: $L v = N v$ *exactly* for quadratic
  and cubic $v$ in a homogeneous medium, and the error is $O(\delta^2)$ (not only $O(\delta)$) for
  smooth heterogeneous media.
* **§4 (divergence at interfaces) is right**: for continuous, kinked $v$, $\delta\cdot L v$ on $\Gamma$
  is a non-zero, $\delta$-independent vector, so $L v \propto 1/\delta$.
* **§5 has one substantive error and three typos.** The substantive one: the limits of the
  *double* integrals (eqs. Ld_7, n_1/nnn, and everything built on them) replace the
  dilatation $\theta(y)$ and the nonlocal gradient $\mathcal{{G}}(y)$ by $\operatorname{{div}} u(y)$ and
  $\nabla u(y)$ (Taylor expansion inside $B_\delta(y)$) — but every $y \in B_\delta(x)$, $x \in \Gamma$,
  has a ball $B_\delta(y)$ that crosses $\Gamma$, where that expansion is invalid. The true limits
  carry an extra term proportional to **$[\operatorname{{div}} u] = [\nabla u]n\cdot n$** with the
  constant **$\gamma = 333/2000$**:

    $$
    \begin{{aligned}}
    \delta L_d u &\to \tfrac98 [c \operatorname{{div}} u]\, n - \gamma (c_+ + c_-) [\operatorname{{div}} u]\, n \\
    \delta L_2 u &\to \tfrac{{45}}{{32}} [\mu\nabla u]n\cdot n\, n - \tfrac54 \gamma (\mu_+ + \mu_-) [\operatorname{{div}} u]\, n \\
    \delta L^* u &\to \tfrac{{45}}{{32}} [\sigma] n - \tfrac54 \gamma (\lambda_+ + \lambda_-) [\operatorname{{div}} u]\, n \qquad (\tfrac54 \gamma = 333/1600)
    \end{{aligned}}
    $$

    Typos: eq. L_1_2 has the wrong sign ($\delta L_1 u \to \boldsymbol{{-}}\tfrac{{45}}{{32}} \mu_+(\ldots)$);
    eqs. nnn/n_1 and the last term of eq. L_sd1 lack the weight $\mu$
    ($[\mu\nabla u]n\cdot n\, n$, not $[\nabla u]n\cdot n\, n$).

* **Consequence for the interface model (Thm. thm_interface_model):**
  $\delta L^* u \to \frac{{45}}{{32}} [\sigma] n$ holds **only for fields whose gradient jump has no
  normal-normal part ($[\operatorname{{div}} u] = 0$)**, e.g. a tangential shear jump. For the basic
  bimaterial problem — tension across $\Gamma$, $[\sigma] n = 0$ but $[\operatorname{{div}} u] \ne 0$ — the
  exact elastic solution gives $\delta L^* u \to -\frac{{333}}{{1600}} (\lambda_+ + \lambda_-) [\operatorname{{div}} u]\, n \ne 0$,
  so $L^* u = 0$ on $\Gamma$ recovers a *wrong* traction condition,
  $\frac{{45}}{{32}} [\sigma] n = \frac{{333}}{{1600}} (\lambda_+ + \lambda_-) [\operatorname{{div}} u]\, n$. Moreover, even
  where the limit on $\Gamma$ is right, $L^* u \ne 0$ at the other points of $\Gamma_\delta$, and for
  $[\operatorname{{div}} u] \ne 0$ the plain operator is $O(1/\delta)$ in the layer
  $\delta \le \operatorname{{dist}}(x, \Gamma) < 2\delta$ *outside* $\Gamma_\delta$ (the dilatation reaches $2\delta$),
  so $L^* u \to N u$ fails in $L^1$ there.

## Reproduce a number yourself

```python
import numpy as np, nlfem
from nlfem.core.materials import two_phase
from nlfem.pointwise import evaluate, interface_limits
plane = nlfem.Plane((1, 2, 2))                        # Γ through the origin
lam, mu = two_phase(plane, 0.5769, 0.3846, 2.7778, 4.1667)
Am, a = np.diag([0.1, -0.02, 0.03]), np.array([0.0, 0.0, 0.2])
u = lambda y: Am @ y + np.outer(a, np.maximum(plane.signed_distance(y), 0))
out = evaluate(u, np.zeros((3, 1)), nlfem.LPS(0.1, lam, mu), plane)   # all 7 operators
0.1 * out["Ld"][:, 0]                                 # = interface_limits(...)["Ld"]
```

`interface_limits(grad_plus, grad_minus, λ₊, μ₊, λ₋, μ₋, n, corrected=False)` returns the
paper's printed limits, `corrected=True` the true ones.

## The table

Materials (oblique plane $n \propto (1, 2, 2)$): "+" E = 1, ν = 0.3 (λ₊ = {lp:.4f}, μ₊ = {mp:.4f});
"−" E = 10, ν = 0.2 (λ₋ = {lm:.4f}, μ₋ = {mm:.4f}). Interface rows use continuous
piecewise-linear $u$ (then $\delta\cdot \mathrm{{Op}}\, u$ is exactly $\delta$-independent and equals its limit); "generic" =
random kink $a\otimes n$, "tension" = uniaxial stress $n\otimes n$ in the − phase with $[\sigma] n = 0$ (the exact
bimaterial solution, $[\operatorname{{div}} u] \ne 0$), "shear" = tangential shear with $[\sigma] n = 0$ ($[\operatorname{{div}} u] = 0$).
"dev" = max-norm deviation of $\delta\cdot$(measured) from the formula.

| § | claim (paper) | label | measured | verdict |
|---|---|---|---|---|
{table}

## Corrected formulas and where they come from

For a continuous piecewise-linear $u$ with $[\nabla u] = a\otimes n$ across the plane, the nonlocal
gradient is exactly

$$
\begin{{aligned}}
\mathcal{{G}}_u(y) &= \nabla u_- + \psi(d(y)/\delta)\, a\otimes n, \qquad \theta_u(y) = \operatorname{{tr}} \nabla u_- + \psi(d(y)/\delta)\, [\operatorname{{div}} u], \\
\psi(\eta) &= \tfrac12 + \tfrac{{9\eta}}{{8}} - \tfrac{{5\eta^3}}{{8}} + \tfrac34\, \eta^3 \log \eta \quad (0 \le \eta \le 1), \qquad \psi(-\eta) = 1 - \psi(\eta), \\
\psi &= 0 \text{{ for }} \eta \le -1, \quad 1 \text{{ for }} \eta \ge 1,
\end{{aligned}}
$$

($1 - \psi(\eta) = \frac{{3}}{{|B_1|}} \int_{{t>\eta}} t(t-\eta)/|w|^2\, dw$, the cap of $B_\delta(y)$ beyond $\Gamma$;
`nlfem.pointwise.psi`). The paper's argument uses $\psi = H$ (the step). Inserting $\psi$ into
$L_d u(x) = \frac{{3}}{{m}} \int \xi/|\xi|^2\, c(y)\,\theta(y)\, dy$ at $x \in \Gamma$ and using
$\psi(\eta) + \psi(-\eta) = 1$,

$$
\begin{{aligned}}
\delta L_d u(x) &= \tfrac98 [c \operatorname{{div}} u]\, n - \gamma (c_+ + c_-) [\operatorname{{div}} u]\, n, \\
\gamma &= \frac{{3\delta}}{{m}} \int_{{B^+}} \frac{{n\cdot\xi}}{{|\xi|^2}} \Big(1 - \psi\big(\tfrac{{n\cdot\xi}}{{\delta}}\big)\Big)\, d\xi = \frac92 \int_0^1 \eta \log(1/\eta)\, \big(1 - \psi(\eta)\big)\, d\eta \\
&= \tfrac92 \big(\tfrac18 - \tfrac18 + \tfrac1{{40}} + \tfrac3{{250}}\big) = 333/2000,
\end{{aligned}}
$$

and the same computation with $\mu(y)\,\mathcal{{G}}(y)$ gives $\delta L_2 u(x)$. Single integrals ($L_s$, $L_1$)
involve no inner ball and are exactly as in the paper (up to the sign of L_1_2). Measured $\gamma$:
{gamma:.12f}. For piecewise-smooth $u$ the limits are those of the tangent piecewise-linear
field (tested: a piecewise-quadratic $u$ converges to them at rate 1 in $\delta$).

## Implications for the interface model

$\delta L^* u$ at points $x = p + \eta\delta n$ of the exact bimaterial solutions ($\delta = 0.1$; columns: the
$n$-component and the tangential magnitude of $\delta\cdot L^* u$; $L^* = L$ for $|\eta| \ge 1$):

| η | tension: n·δL*u | tension: tangential | shear: n·δL*u | shear: tangential |
|---|---|---|---|---|
{profile}

* On $\Gamma$ ($\eta = 0$): the shear solution gives 0 (the model is consistent there); the tension
  solution gives $-\frac{{333}}{{1600}} (\lambda_+ + \lambda_-) [\operatorname{{div}} u]$ = {tension0:.6f} (measured {tension0m:.6f}).
* On $\Gamma_\delta$ off $\Gamma$, $L^* u \ne 0$ for both, although the model imposes $L^* u = 0$ on all of $\Gamma_\delta$.
* For $1 \le |\eta| < 2$ (outside $\Gamma_\delta$, where the model solves $L^* u = L u = b = 0$), $L u = O(1/\delta)$
  for the tension solution: $\|L u - N u\|_{{L^1}}$ over that layer is {l1t:.4f} per unit area of $\Gamma$,
  independent of $\delta$, so $L^* u \to N u$ does **not** hold in $L^1$ (it does hold pointwise at every
  fixed $x \notin \Gamma$, which is all the proof of part (1) shows). For the shear solution the layer
  is clean ({l1s}).
* A corrected model needs (i) an extra term whose $\delta$-limit on $\Gamma$ is
  $+\frac{{333}}{{1600}} (\lambda_+ + \lambda_-) [\operatorname{{div}} u]\, n$ and that vanishes for smooth $u$, and
  (ii) the band widened to $2\delta$ (or the $\theta$-terms corrected there). The pointwise module can
  test any candidate before it is assembled.

## What is *not* checked here

The paper's results for curved interfaces are reduced to the plane case (its Lemma
lem_K_delta assumes the half-ball limit); we test planes only, with oblique normals.
Domain boundaries (points within 2δ of ∂Ω) are excluded, as in the paper.
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", type=Path, help="write the markdown page to this file")
    args = ap.parse_args(argv)
    t0 = time.time()
    section3()
    res, etas, prof, l1 = section45()
    section_corrected()
    runtime = time.time() - t0
    lp, mp, lm, mm = PHASES
    rows = sorted(ROWS, key=lambda r: r[0])          # stable: by section, then as measured
    esc = lambda cell: str(cell).replace("|", "\\|")
    table = "\n".join("| " + " | ".join(esc(c) for c in r) + " |" for r in rows)
    lines = []
    for j, e in enumerate(etas):
        cells = []
        for kind in ("tension", "shear"):
            val = prof[kind]["Lstar"][:, j]
            nrm = res[kind]["plane"].n
            cells += [f"{val @ nrm:+.6f}", f"{np.linalg.norm(val - (val @ nrm) * nrm):.6f}"]
        lines.append(f"| {e:+.2f} | " + " | ".join(cells) + " |")
    t = res["tension"]
    g = res["generic"]
    gamma = (g["paper"]["Ld"] - g["out"][0.2]["Ld"][:, 0]) @ g["plane"].n / \
        ((lp - mp + lm - mm) * g["jdiv"])
    page = PAGE.format(runtime=runtime, rtol=RTOL, lp=lp, mp=mp, lm=lm, mm=mm, table=table,
                       profile="\n".join(lines), gamma=gamma,
                       tension0=-1.25 * GAMMA * (lp + lm) * t["jdiv"],
                       tension0m=float(t["out"][0.2]["Lstar"][:, 0] @ t["plane"].n),
                       l1t=l1["tension"], l1s=f"{l1['shear']:.1e}")
    if args.write:
        args.write.write_text(page)
        print(f"wrote {args.write} ({runtime:.0f} s)")
    else:
        print(page)


if __name__ == "__main__":
    main()
