"""Exact derivation (sympy) of the constants behind docs/verification.md.

Run:  python benchmarks/derive_interface_constants.py

Derives, with δ = 1 (every quantity below is δ-independent after the stated scaling):

* eq. zzzz1:  30/|B| ∫_B z_i z_j z_k z_l / |z|⁴ dz  (= 2(δ_ij δ_kl + δ_ik δ_jl + δ_il δ_jk))
* eq. identity_identity:  ∫_B w⊗w/|w|² dw = |B|/3 I
* Lemma lem_K_delta:  δ K_δ = 1/|B| ∫_{half ball} z⊗z⊗z/|z|⁴:  K_nnn = 3/16, K_ntt = 3/32
* eq. Ld_6:  3δ/|B| ∫_{half ball} z/|z|² dz = 9/8 n
* the dilatation profile ψ(η) next to a plane kink (θ = tr∇u₋ + [div u] ψ(d/δ)):
  1 − ψ(η) = 3/|B| ∫_{cap t>η} t (t−η)/|w|² dw
* γ = 3/|B| ∫_{half ball u>0} (1 − ψ(n·y)) n·y/|y|² dy = 9/2 ∫₀¹ η log(1/η)(1−ψ(η)) dη = 333/2000

and (:func:`derive_corrected`) the constants of the corrected operator L*_c:
κ = 1/4 and the Gram matrix of the kinked affine fit on Γ (non-singular).

The package itself does not depend on sympy.
"""
from __future__ import annotations

import sympy as sp


def derive() -> dict:
    r, u, phi, eta, t = sp.symbols("r u phi eta t", positive=True)
    uu = sp.symbols("uu", real=True)                   # cos(polar angle) ∈ [−1, 1]
    m = sp.Rational(4, 3) * sp.pi
    st = sp.sqrt(1 - uu ** 2)
    om = (st * sp.cos(phi), st * sp.sin(phi), uu)

    def sphere(f, ulo=-1, uhi=1):
        return sp.integrate(sp.integrate(f, (phi, 0, 2 * sp.pi)), (uu, ulo, uhi))

    out = {}
    # zzzz1: radial part ∫_0^1 r^4/r^4 r^2 dr = 1/3
    out["zzzz1_1111"] = sp.simplify(30 / m * sp.Rational(1, 3) * sphere(om[0] ** 4))
    out["zzzz1_1122"] = sp.simplify(30 / m * sp.Rational(1, 3) * sphere(om[0] ** 2 * om[1] ** 2))
    out["zzzz1_1112"] = sp.simplify(30 / m * sp.Rational(1, 3) * sphere(om[0] ** 3 * om[1]))
    # identity_identity: ∫ w_i w_j/|w|² = (1/3)∫ ω_i ω_j dω  → divide by |B|/3
    out["identity_11_over_m3"] = sp.simplify(sp.Rational(1, 3) * sphere(om[0] ** 2) / (m / 3))
    out["identity_12_over_m3"] = sp.simplify(sp.Rational(1, 3) * sphere(om[0] * om[1]) / (m / 3))
    # Lemma lem_K_delta, half ball u > 0, normal = e3: radial ∫ r^3/r^4 r^2 = 1/2
    out["K_nnn"] = sp.simplify(sp.Rational(1, 2) / m * sphere(om[2] ** 3, 0, 1))
    out["K_ntt"] = sp.simplify(sp.Rational(1, 2) / m * sphere(om[2] * om[0] ** 2, 0, 1))
    out["K_ttt"] = sp.simplify(sp.Rational(1, 2) / m * sphere(om[0] ** 3, 0, 1))
    # eq. Ld_6: 3/m ∫_{u>0} ω r^{-1} r^2 dr dω, radial ∫ r dr = 1/2
    out["Ld_6"] = sp.simplify(3 / m * sp.Rational(1, 2) * sphere(om[2], 0, 1))
    # ψ: 1 − ψ(η) = 3/m ∫_{u>η} ∫_{η/u}^{1} (r u)(r u − η) dr du · 2π  (0 < η ≤ 1)
    inner = sp.integrate((r * u) * (r * u - eta), (r, eta / u, 1))
    one_minus_psi = sp.simplify(3 / m * 2 * sp.pi * sp.integrate(sp.expand(inner), (u, eta, 1)))
    out["one_minus_psi"] = sp.expand(one_minus_psi)
    out["psi(0+)"] = sp.limit(1 - one_minus_psi, eta, 0, "+")
    out["psi(1)"] = sp.simplify((1 - one_minus_psi).subs(eta, 1))
    # γ = 9/2 ∫_0^1 η log(1/η) (1 − ψ(η)) dη   (from 3δ/m ∫_{u>0} u (1−ψ(r u)) r dr dω)
    gamma = sp.integrate(sp.Rational(9, 2) * eta * sp.log(1 / eta) * one_minus_psi, (eta, 0, 1))
    out["gamma"] = sp.nsimplify(sp.simplify(gamma))
    # the same γ straight from the double integral over the half ball (check of the
    # change of variables η = r u)
    gamma2 = 3 / m * 2 * sp.pi * sp.integrate(
        sp.integrate(u * one_minus_psi.subs(eta, r * u) * r, (r, 0, 1)), (u, 0, 1))
    out["gamma_direct"] = sp.nsimplify(sp.simplify(gamma2))
    out["5/4 gamma"] = sp.Rational(5, 4) * out["gamma"]
    out.update(derive_corrected())
    return out


def derive_corrected() -> dict:
    """Constants of the corrected operator L*_c (nlfem.interface.corrected, docs/interfaces.md).

    * κ: the traction term (κ/δ) 1_{|d|<2δ} [σ(Π u)]n is the band average of the
      surface delta [σ]n δ_Γ when ∫_{−2δ}^{2δ} κ/δ dd = 1, i.e. κ = 1/4;
    * the Gram matrix of the kinked affine basis (1, ξ₁, ξ₂, ξ₃, ξ₃₊) over the unit
      ball centred on Γ (normal e₃, R = 1): its determinant is non-zero, so Π_x is
      well defined on Γ and reproduces every field of V (a projection onto V);
    * the kink coefficient of Π_x u on Γ for u = α ξ₃₊ + (affine) is α exactly
      (checked by solving the Gram system with the moments of u).
    """
    eta = sp.symbols("eta", real=True)
    kappa = sp.symbols("kappa", positive=True)
    out = {"kappa": sp.solve(sp.Eq(sp.integrate(kappa, (eta, -2, 2)), 1), kappa)[0]}
    r, phi = sp.symbols("r phi", positive=True)
    uu = sp.symbols("uu", real=True)
    st = sp.sqrt(1 - uu ** 2)
    xi = (r * st * sp.cos(phi), r * st * sp.sin(phi), r * uu)

    def ball(f, ulo=-1, uhi=1):
        return sp.integrate(sp.integrate(sp.integrate(f * r ** 2, (r, 0, 1)), (phi, 0, 2 * sp.pi)),
                            (uu, ulo, uhi))

    basis = [sp.Integer(1), xi[0], xi[1], xi[2]]
    n = len(basis) + 1
    G = sp.zeros(n, n)
    for i in range(n):
        for j in range(n):
            if i < 4 and j < 4:
                G[i, j] = ball(basis[i] * basis[j])
            else:
                fi = basis[i] if i < 4 else xi[2]
                fj = basis[j] if j < 4 else xi[2]
                G[i, j] = ball(fi * fj, 0, 1)             # d_+ vanishes on the − half
    out["gram_eta0"] = sp.simplify(G)
    out["gram_eta0_det"] = sp.simplify(G.det())
    alpha, c0, g3 = sp.symbols("alpha c0 g3")
    rhs = sp.Matrix([ball(bi * (c0 + g3 * xi[2])) + ball(bi * alpha * xi[2], 0, 1)
                     for bi in basis] + [ball(xi[2] * (c0 + g3 * xi[2] + alpha * xi[2]), 0, 1)])
    coef = sp.simplify(G.LUsolve(rhs))
    out["kink_coefficient_recovered"] = sp.simplify(coef[4])
    return out


if __name__ == "__main__":
    for k, v in derive().items():
        print(f"{k:22s} = {v}")
