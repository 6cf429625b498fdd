"""MPI side of tests/test_pin_distributed.py: ``mpiexec -n P python pin_case.py OUT.npz``.

Assembles with nlfem.distributed the structured cubic case of :func:`pin_build` (the true
material and λ, μ swapped) and the bimaterial bar of :func:`sym_iface_build` (the symmetric
surface model with the corrected interface model), and writes, on rank 0, the gathered
matrices (CSR arrays).
"""
import pathlib
import sys

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import nlfem  # noqa: E402

#: body 4³ cells + a 2-cell layer, δ = h = 1/4 (the cubic truth holds on the free rows)
N_BODY, DELTA, LAM, MU = 4, 0.25, 1.5, 1.0


def pin_build():
    from core_helpers import box_mesh, vector_basis

    return vector_basis(box_mesh(N_BODY, 2))


def sym_iface_build():
    """``(basis, model, assemble keywords)``: bar [−0.6, 0.6] × [0, 0.5]², h = δ = 0.1, Γ: x = 0,
    contrast 10, every face free; interface "corrected", surface "symmetric"."""
    import skfem

    from nlfem.interface import side_materials

    mesh = skfem.MeshTet.init_tensor(np.linspace(-0.6, 0.6, 13), *[np.linspace(0, 0.5, 6)] * 2)
    basis = skfem.Basis(mesh, skfem.ElementVector(skfem.ElementTetP1()))
    plane = nlfem.Plane((1.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    lam, mu = side_materials(mesh, plane, plus=nlfem.lame_from_young(20.0, 0.2),
                             minus=nlfem.lame_from_young(2.0, 0.45))
    kw = dict(interface=nlfem.Interface(plane, "corrected"), surface=nlfem.Surface("symmetric"))
    return basis, nlfem.LPS(0.1, lam, mu), kw


if __name__ == "__main__":
    import nlfem.distributed as nd
    from petsc4py import PETSc

    comm = PETSc.COMM_WORLD
    basis = pin_build()
    out = {}
    for key, (lam, mu) in (("true", (LAM, MU)), ("swapped", (MU, LAM))):
        dA = nd.assemble(basis, nlfem.LPS(DELTA, lam, mu), options=nlfem.Options(threads=1))
        K = dA.to_scipy()
        if comm.getRank() == 0:
            out[f"{key}_data"], out[f"{key}_indices"], out[f"{key}_indptr"] = \
                K.data, K.indices, K.indptr
        dA.mat.destroy()
    basis, model, kw = sym_iface_build()
    dA = nd.assemble(basis, model, options=nlfem.Options(threads=1), **kw)
    K = dA.to_scipy()
    if comm.getRank() == 0:
        out["sym_iface_data"], out["sym_iface_indices"], out["sym_iface_indptr"] = \
            K.data, K.indices, K.indptr
    dA.mat.destroy()
    if comm.getRank() == 0:
        out["ranks"] = np.array(comm.getSize())
        np.savez(sys.argv[1], **out)
