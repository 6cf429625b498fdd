"""The distributed assembly pinned by an independent truth, not only by the serial matrix.

tests/test_distributed.py compares the gathered PETSc matrices with the serial assembly;
here the matrix gathered from 2 MPI ranks (tests/mpi_scripts/pin_case.py) must itself
satisfy the cubic truth ``K I u = ∫ (−N u) φ_i`` on every free row of a
translation-invariant mesh (δ = h), and its mutation twin shows that the check fails when
the gathered matrix is scaled, loses a row, or was assembled with λ and μ swapped (the
swapped matrix also comes from the ranks).  Skipped like tests/test_distributed.py
without petsc4py, mpi4py or mpiexec.
"""
import importlib.util
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest
import scipy.sparse as sp

from nlfem.fe import interpolate
from nlfem.loads import body_force, layer_dofs
from nlfem.manufactured import cubic_field

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "mpi_scripts"))

from mutations import assert_twin, mutations  # noqa: E402
from pin_case import DELTA, LAM, MU, pin_build, sym_iface_build  # noqa: E402

MISSING = [m for m in ("mpi4py", "petsc4py") if importlib.util.find_spec(m) is None]
MPIEXEC = shutil.which("mpiexec")
REQUIRE = os.environ.get("NLFEM_REQUIRE_MPI") == "1"
pytestmark = pytest.mark.skipif((bool(MISSING) or MPIEXEC is None) and not REQUIRE,
                                reason=f"needs {', '.join(MISSING) or 'mpiexec'} "
                                       "(docs/install.md, 'MPI and PETSc')")


@pytest.fixture(scope="module")
def gathered(tmp_path_factory):
    if MISSING or MPIEXEC is None:
        pytest.fail(f"NLFEM_REQUIRE_MPI=1 but {', '.join(MISSING) or 'mpiexec'} is missing")
    out = tmp_path_factory.mktemp("mpi_pin") / "pin.npz"
    cmd = [MPIEXEC, "-n", "2", "--allow-run-as-root", "--oversubscribe", sys.executable,
           str(HERE / "mpi_scripts" / "pin_case.py"), str(out)]
    env = dict(os.environ, NLFEM_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env,
                          cwd=str(HERE / "mpi_scripts"))
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    data = dict(np.load(out))
    assert int(data["ranks"]) == 2
    basis = pin_build()
    N = basis.N
    mats = {k: sp.csr_matrix((data[f"{k}_data"], data[f"{k}_indices"], data[f"{k}_indptr"]),
                             shape=(N, N)) for k in ("true", "swapped")}
    u = cubic_field(1)
    F = body_force(basis, lambda x: -u.navier(LAM, MU)(x))
    free = np.setdiff1d(np.arange(N), layer_dofs(basis, 2 * DELTA))
    b2 = sym_iface_build()[0]
    mats["sym_iface"] = sp.csr_matrix((data["sym_iface_data"], data["sym_iface_indices"],
                                       data["sym_iface_indptr"]), shape=(b2.N, b2.N))
    return dict(mats=mats, uI=interpolate(basis, u), F=F, free=free)


def residual(c, A):
    r = (A @ c["uI"] - c["F"])[c["free"]]
    return float(np.abs(r).max() / np.abs(c["F"][c["free"]]).max())


def test_gathered_matrix_is_exact_for_cubic_fields_and_its_twin(gathered):
    """Measured 1e-14; twin: K × s: 1, 0.5, 1, 2; a free dof's rows dropped: 1.0; λ ↔ μ on
    the ranks: 0.32 (tolerance 1e-11)."""
    c = gathered
    K = c["mats"]["true"]
    g = int(c["free"][np.argmax(np.abs(c["F"][c["free"]]))] // 3)
    assert_twin(lambda A: residual(c, A), K,
                mutations(K, drop=[g], extra={"lambda <-> mu": c["mats"]["swapped"]}), tol=1e-11)


def test_symmetric_surface_with_the_corrected_interface_on_two_ranks(gathered):
    """surface 'symmetric' + interface 'corrected' (issue 29 §4): the matrix gathered from 2
    ranks is the serial one to 1e-12 (its rows are checked serially in
    tests/test_untested_paths.py); non-symmetric (the interface rows)."""
    import nlfem

    basis, model, kw = sym_iface_build()
    Ks = nlfem.assemble(basis, model, options=nlfem.Options(threads=1), **kw)
    Kd = gathered["mats"]["sym_iface"]
    scale = abs(Ks).max()
    assert abs(Kd - Ks).max() <= 1e-12 * scale
    K0 = nlfem.assemble(basis, model, options=nlfem.Options(threads=1))
    assert abs(Ks - K0).max() >= 1e-3 * scale                  # both models changed rows
    assert abs(Ks - Ks.T).max() >= 1e-3 * scale                # the interface rows are not symmetric
