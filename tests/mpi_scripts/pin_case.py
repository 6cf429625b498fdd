"""MPI side of tests/test_pin_distributed.py: ``mpiexec -n P python pin_case.py OUT.npz``.

Assembles the structured cubic case of :func:`pin_build` with nlfem.distributed (the true
material and λ, μ swapped) and writes, on rank 0, the gathered matrices (CSR arrays).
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
    if comm.getRank() == 0:
        out["ranks"] = np.array(comm.getSize())
        np.savez(sys.argv[1], **out)
