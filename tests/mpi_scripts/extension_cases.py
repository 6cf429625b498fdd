"""MPI side of tests/test_extensions.py: ``mpiexec -n P python extension_cases.py OUT.npz``.

Registers the user models of user_models.py through the protocol and assembles, with
nlfem.distributed, the coupling bar of dist_cases.build_region with the user interface
variant, with the user surface model, and with the user surface model in a region; writes
the gathered matrices (CSR arrays) on rank 0, and the message each rank got for the user
region kind (which declares it cannot work on ranks).
"""
import json
import sys

import numpy as np

from dist_cases import build_region
from user_models import AllLocal, case_keywords, register_all

import nlfem
import nlfem.distributed as nd
from petsc4py import PETSc

register_all()
comm = PETSc.COMM_WORLD
out, meta = {}, {"ranks": comm.getSize()}
basis, model, _, _, _ = build_region("corrected")
for key, kw in case_keywords().items():
    dA = nd.assemble(basis, model, options=nlfem.Options(threads=1), **kw)
    K = dA.to_scipy()
    if comm.getRank() == 0:
        out[f"{key}_data"], out[f"{key}_indices"], out[f"{key}_indptr"] = \
            K.data, K.indices, K.indptr
    dA.mat.destroy()
try:
    nd.assemble(basis, model, region=AllLocal())
except ValueError as err:
    meta["region_error"] = str(err)
if comm.getRank() == 0:
    np.savez(sys.argv[1], **out)
    with open(sys.argv[1] + ".json", "w") as fh:
        json.dump(meta, fh)
