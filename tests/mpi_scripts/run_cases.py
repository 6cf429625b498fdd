"""MPI side of tests/test_distributed.py: ``mpiexec -n P python run_cases.py OUT.npz [--region]``.

Assembles and solves every case of dist_cases.CASES, dist_cases.REGION_CASES and
dist_cases.SURFACE_CASES with nlfem.distributed and writes, on rank 0, the gathered
matrices (CSR arrays), solutions, solver info, per-rank statistics and the messages of
the bad set-ups to OUT.npz; with ``--region`` only the coupling cases (REGION_CASES with a
region) and the surface cases.
"""
import json
import sys

import numpy as np

from dist_cases import CASES, NUS, REGION_CASES, SURFACE_CASES, build, build_region, \
    build_surface

import nlfem
import nlfem.distributed as nd
from petsc4py import PETSc

comm = PETSc.COMM_WORLD
out = {}
meta = {"ranks": comm.getSize(), "cases": {}}


def keep(key, dA, u, info):
    K = dA.to_scipy()
    stats = comm.tompi4py().gather(dA.stats, root=0)
    if comm.getRank() == 0:
        out[f"{key}_data"], out[f"{key}_indices"] = K.data, K.indices
        out[f"{key}_indptr"] = K.indptr
        out[f"{key}_u"] = u
        meta["cases"][key] = {"info": info, "stats": stats}


for name in REGION_CASES:
    if "--region" in sys.argv and not REGION_CASES[name][1]:
        continue
    basis, model, kw, D, f = build_region(name)
    dA = nd.assemble(basis, model, options=nlfem.Options(threads=1), **kw)
    u, info = nd.solve(dA, f, D=D, tol=1e-12)
    keep(name, dA, u, info)
    dA.mat.destroy()
for name in SURFACE_CASES:
    basis, model, kw, D, f = build_surface(name)
    dA = nd.assemble(basis, model, options=nlfem.Options(threads=1), **kw)
    u, info = nd.solve(dA, f, D=D, tol=1e-12)
    keep(name, dA, u, info)
    dA.mat.destroy()
if "--region" in sys.argv:
    if comm.getRank() == 0:
        np.savez(sys.argv[1], **out)
        with open(sys.argv[1] + ".json", "w") as fh:
            json.dump(meta, fh)
    sys.exit(0)
for name in CASES:
    basis, model, kw, D, f = build(name)
    dA = nd.assemble(basis, model, options=nlfem.Options(threads=1), **kw)
    u, info = nd.solve(dA, f, D=D, tol=1e-10)
    keep(name, dA, u, info)
    dA.mat.destroy()
for nu in NUS:
    basis, model, kw, D, f = build("p1_halo", nu)
    dA = nd.assemble(basis, model, options=nlfem.Options(threads=1), **kw)
    u, info = nd.solve(dA, f, D=D, tol=1e-10)
    keep(f"nu{nu}", dA, u, info)
    dA.mat.destroy()

# bad set-ups: every rank must raise the same ValueError (no hang)
errors = {}
basis, model, kw, D, f = build("p1_homogeneous")
try:
    nd.assemble(basis, model, partition=np.zeros(basis.mesh.t.shape[1], dtype=int))
except ValueError as err:
    errors["empty_rank"] = str(err)
try:
    nd.assemble(basis, type(model)(0.9, 1.0, 1.0))
except ValueError as err:
    errors["halo"] = str(err)
# coupling: the region check that fails on one rank only (its rows reach the prescribed
# face x = -0.6, all in rank 0's part) and the band check (the same on every rank)
from nlfem.coupling import Region, box_region, near  # noqa: E402

basis, model, kw, D, f = build_region("region_alali")
face = np.flatnonzero(basis.doflocs[0] <= -0.6 + 1e-9)
try:
    nd.assemble(basis, model, region=Region(box_region([-0.6, 0, 0], [-0.3, 1, 1]), constrained=face),
                options=nlfem.Options(threads=1))
except ValueError as err:
    errors["region_constraints"] = str(err)
try:
    nd.assemble(basis, model, region=near(kw["interface"].geometry, 0.05),
                interface=kw["interface"], options=nlfem.Options(threads=1))
except ValueError as err:
    errors["region_band"] = str(err)
meta["errors"] = comm.tompi4py().gather(errors, root=0)
if comm.getRank() == 0:
    np.savez(sys.argv[1], **out)
    with open(sys.argv[1] + ".json", "w") as fh:
        json.dump(meta, fh)
