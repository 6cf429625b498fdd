"""Mesh and result files: reading meshes, writing VTU/XDMF results and JSON summaries.

Everything goes through meshio, so any format meshio reads can be a mesh
(Gmsh ``.msh``, ``.vtu``, ``.xdmf``, ``.mesh``, ...) and the results open in
ParaView directly.

Every file is written atomically (:func:`atomic_path`): to a temporary name in
the same folder, renamed over the target only when complete, and removed on any
error or Ctrl-C, so a result file on disk is always whole.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from skfem import MeshTet

from .meshes import (edge_lengths, element_volumes, from_meshio, mesh_size, radius_ratio,
                     to_meshio)

__all__ = ["read_mesh", "write_mesh", "write_results", "write_xdmf", "write_summary", "mesh_info",
           "cost_estimate", "local_nnz", "vertex_values", "atomic_path", "check_outputs",
           "RESULT_FORMATS"]

RESULT_FORMATS = ("vtu", "xdmf")


@contextmanager
def atomic_path(path):
    """Yield a temporary path next to ``path``; rename it to ``path`` when the block succeeds.

    The temporary name ``.NAME.tmp-PID.SUFFIX`` keeps the suffix (meshio picks the
    format by it).  On any exception, ``KeyboardInterrupt`` included, the
    temporary file is deleted and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def check_outputs(paths, force: bool) -> None:
    """Raise ``FileExistsError`` naming the first existing file of ``paths`` unless ``force``."""
    if force:
        return
    for p in paths:
        if Path(p).exists():
            raise FileExistsError(f"output file {p} exists; use --force to overwrite it "
                                  "(or choose another --out or output.name)")


def read_mesh(path) -> MeshTet:
    """Read a tetrahedral mesh with meshio (physical groups → subdomains and boundaries).

    Tagged tetrahedra (Gmsh physical volumes) become ``mesh.subdomains`` and tagged
    triangles (Gmsh physical surfaces) ``mesh.boundaries`` (``{name: facet indices}``,
    :func:`nlfem.app.meshes.from_meshio`), so a physical surface is a boundary name for
    :func:`nlfem.loads.boundary_facets`.

    Parameters
    ----------
    path
        Any file meshio reads.

    Raises
    ------
    FileNotFoundError
        When the file does not exist.
    ValueError
        When meshio cannot read it or it holds cells other than linear tetrahedra.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    m = _meshio_read(path)
    return from_meshio(m, name=str(path))


def _meshio_read(path: Path):
    """``meshio.read`` without its side effects.

    meshio prints every failed attempt and calls ``sys.exit(1)`` when no reader
    succeeds; here each candidate reader is tried in turn (Gmsh first for
    ``.msh``) and a failure is a ``ValueError``.
    """
    import meshio

    suffixes = [s.lower() for s in Path(path).suffixes]
    ext = "".join(suffixes[-2:]) if "".join(suffixes[-2:]) in meshio.extension_to_filetypes \
        else (suffixes[-1] if suffixes else "")
    formats = list(meshio.extension_to_filetypes.get(ext, []))
    if not formats:
        try:
            return meshio.read(path)
        except SystemExit:
            raise ValueError(f"{path}: meshio cannot read this file") from None
        except Exception as err:
            raise ValueError(f"{path}: meshio cannot read this file ({err})") from None
    if "gmsh" in formats:
        formats = ["gmsh"] + [f for f in formats if f != "gmsh"]
    problems = []
    for fmt in formats:
        try:
            with contextlib.redirect_stdout(io.StringIO()), \
                    contextlib.redirect_stderr(io.StringIO()):      # meshio's own messages
                return meshio.read(str(path), file_format=fmt)
        except SystemExit:
            problems.append(f"not {fmt}")
        except Exception as err:  # meshio raises many kinds for corrupt files
            problems.append(f"not {fmt}" + (f": {err}" if str(err) else ""))
    if not problems:
        raise ValueError(f"{path}: unknown mesh format {path.suffix!r}")
    raise ValueError(f"{path}: not a readable mesh ({'; '.join(problems)})")


def write_mesh(path, mesh: MeshTet) -> Path:
    """Write ``mesh`` with its subdomains as integer cell data ``material_id`` (1, 2, ...).

    For Gmsh files the data is ``gmsh:physical`` and the names go to the
    physical names, so :func:`read_mesh` gives the same subdomains back; other
    formats keep the names in ``field_data``.
    """
    path = Path(path)
    names = list((mesh.subdomains or {}).keys())
    tag = np.zeros(mesh.t.shape[1], dtype=np.int32)
    for i, name in enumerate(names):
        tag[mesh.subdomains[name]] = i + 1
    field = {name: np.array([i + 1, 3]) for i, name in enumerate(names)}
    key = "gmsh:physical" if path.suffix == ".msh" else "material_id"
    cell = {key: tag}
    if key == "gmsh:physical":
        cell["gmsh:geometrical"] = tag
    m = to_meshio(mesh, cell_data=cell, field_data=field)
    with atomic_path(path) as tmp:
        if path.suffix == ".msh":
            m.write(tmp, file_format="gmsh22", binary=False)
        else:
            m.write(tmp)
    return path


def vertex_values(basis, u: np.ndarray) -> np.ndarray:
    """Vertex values of a vector field, shape ``(nverts, 3)`` (P1 or P2 dofs)."""
    return np.asarray(u)[basis.nodal_dofs].T.copy()


def write_results(path, mesh: MeshTet, point_data: dict, cell_data: dict) -> Path:
    """Write the solution fields with meshio; the suffix (.vtu or .xdmf) picks the format.

    Parameters
    ----------
    path
        Output file (``.vtu`` or ``.xdmf``).
    mesh
        The mesh (vertex values only; P2 fields are written at the vertices).
    point_data
        ``{name: (nverts,) or (nverts, 3)}``.
    cell_data
        ``{name: (nelems,)}``.
    """
    path = Path(path)
    fmt = path.suffix.lstrip(".")
    if fmt not in RESULT_FORMATS:
        raise ValueError(f"result format must be one of {', '.join(RESULT_FORMATS)}, "
                         f"got {path.suffix!r} ({path})")
    if fmt == "xdmf":
        return write_xdmf(path, mesh, point_data, cell_data)
    m = to_meshio(mesh, point_data=point_data, cell_data=cell_data)
    with atomic_path(path) as tmp:
        m.write(tmp)
    return path


def _xml_array(a: np.ndarray) -> str:
    a = np.asarray(a)
    a2 = a.reshape(a.shape[0], -1)
    fmt = "%d" if np.issubdtype(a.dtype, np.integer) else "%.17g"
    return "\n".join(" ".join(fmt % v for v in row) for row in a2)


def _xml_item(a: np.ndarray) -> str:
    a = np.asarray(a)
    if np.issubdtype(a.dtype, np.integer):
        a = a.astype(np.int64)
        kind, prec = "Int", 8
    else:
        a = a.astype(np.float64)
        kind, prec = "Float", 8
    dims = " ".join(str(d) for d in a.shape)
    return (f'<DataItem DataType="{kind}" Dimensions="{dims}" Format="XML" '
            f'Precision="{prec}">\n{_xml_array(a)}\n</DataItem>')


def write_xdmf(path, mesh: MeshTet, point_data: dict, cell_data: dict) -> Path:
    """Write an XDMF 3 file with all data inline (XML), so no HDF5 library is needed.

    ParaView opens it with its XDMF reader; meshio reads it when ``h5py`` is
    installed (meshio's XDMF module imports h5py unconditionally).
    """
    path = Path(path)
    parts = ['<?xml version="1.0"?>', '<Xdmf Version="3.0">', "<Domain>",
             '<Grid Name="nlfem" GridType="Uniform">',
             f'<Topology TopologyType="Tetrahedron" NumberOfElements="{mesh.t.shape[1]}">',
             _xml_item(mesh.t.T), "</Topology>", '<Geometry GeometryType="XYZ">',
             _xml_item(mesh.p.T), "</Geometry>"]
    for center, data in (("Node", point_data), ("Cell", cell_data)):
        for name, arr in data.items():
            arr = np.asarray(arr)
            atype = "Vector" if arr.ndim == 2 and arr.shape[1] == 3 else "Scalar"
            parts += [f'<Attribute Name="{name}" AttributeType="{atype}" Center="{center}">',
                      _xml_item(arr), "</Attribute>"]
    parts += ["</Grid>", "</Domain>", "</Xdmf>"]
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(parts) + "\n")
    return path


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_summary(path, summary: dict) -> Path:
    """Write ``summary`` as indented JSON (numpy values converted, NaN → null)."""
    path = Path(path)
    text = json.dumps(_jsonable(summary), indent=2) + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path


#: memory model of the assembly (see :func:`cost_estimate`): bytes per nonzero of K and a base
ASSEMBLY_BYTES_PER_NNZ = 12.5
ASSEMBLY_BASE_MIB = 80.0


def cost_estimate(mesh: MeshTet, delta: float, element: str = "P1", dilatation: bool = True,
                  sample: int = 2000) -> dict:
    """Cost of the nonlocal matrix before anything is assembled.

    Two dofs couple when their basis functions come within δ of a common
    quadrature point: for the shear form their nodes lie within about
    ``δ + 1.5 h``, with the dilatation form (λ ≠ μ) within ``2δ + 1.5 h``.
    The nodes within that reach are counted with a k-d tree for a sample of
    nodes (so the truncation at the mesh boundary is accounted for).

    Parameters
    ----------
    mesh
        The mesh.
    delta
        The horizon.
    element
        ``"P1"`` or ``"P2"`` (P2 adds the edge midpoints as nodes).
    dilatation
        Whether the dilatation form is assembled (False when λ = μ everywhere).
    sample
        How many nodes to sample.

    Returns
    -------
    dict
        ``delta``, ``delta_over_h``, ``ndofs``, ``nnz_per_row``,
        ``nnz_estimate``, ``memory_mib`` (CSR storage of K: 12 bytes per
        nonzero), ``assembly_peak_mib`` (the predicted rise of the resident
        memory while :func:`nlfem.assemble` runs on 2 threads: about
        ``ASSEMBLY_BYTES_PER_NNZ`` bytes per nonzero — the CSR arrays (12 bytes),
        the pattern entries no bond reaches and the rows two threads share, most
        of it released before the CSR index arrays are made — plus
        ``ASSEMBLY_BASE_MIB``; fitted to ``benchmarks/bench_assembly.py scale``
        (16³–32³ cells, δ = 2h), whose table compares it with the measured peak) and ``nnz_local`` (the local stiffness matrix, for
        comparison).
    """
    from scipy.spatial import cKDTree

    if not (isinstance(delta, (int, float)) and math.isfinite(delta) and delta > 0):
        raise ValueError(f"delta must be a positive number, got {delta!r}")
    h = mesh_size(mesh)
    nodes = mesh.p
    if element == "P2":
        nodes = np.hstack([nodes, 0.5 * (mesh.p[:, mesh.edges[0]] + mesh.p[:, mesh.edges[1]])])
    nnodes = nodes.shape[1]
    ndofs = 3 * nnodes
    tree = cKDTree(nodes.T)
    rng = np.random.default_rng(0)
    pick = rng.choice(nnodes, size=min(sample, nnodes), replace=False)
    reach = (2.0 if dilatation else 1.0) * delta + 1.5 * h
    per_row = 3.0 * tree.query_ball_point(nodes[:, pick].T, reach, return_length=True).mean()
    nnz = ndofs * per_row
    return {
        "delta": float(delta),
        "delta_over_h": float(delta / h),
        "ndofs": int(ndofs),
        "nnz_per_row": float(per_row),
        "nnz_estimate": float(nnz),
        "memory_mib": float(nnz * 12 / 2 ** 20),
        "assembly_peak_mib": float(nnz * ASSEMBLY_BYTES_PER_NNZ / 2 ** 20 + ASSEMBLY_BASE_MIB),
        "nnz_local": float(local_nnz(mesh, element)),
    }


def local_nnz(mesh: MeshTet, element: str = "P1") -> int:
    """nnz of the local stiffness pattern: 9 per node pair sharing an element.

    An upper bound of ``local_stiffness(...).nnz``: scikit-fem drops entries that
    vanish exactly (e.g. on axis-aligned elements).
    """
    import scipy.sparse as sp

    conn = mesh.t
    nnodes = mesh.p.shape[1]
    if element == "P2":
        conn = np.vstack([mesh.t, nnodes + mesh.t2e])
        nnodes += mesh.edges.shape[1]
    ne = conn.shape[1]
    B = sp.csr_matrix((np.ones(conn.size), (conn.ravel(), np.tile(np.arange(ne), conn.shape[0]))),
                      shape=(nnodes, ne))
    return int(9 * (B @ B.T).nnz)


def mesh_info(mesh: MeshTet) -> dict:
    """Size, quality and subdomains of a mesh.

    Returns
    -------
    dict
        ``nverts``, ``nelems``, ``h`` (:func:`nlfem.app.meshes.mesh_size`),
        ``edge_min``/``edge_max``, ``volume``, ``bbox``, quality statistics
        (radius ratio 3 r_in / r_circ: ``quality_min``, ``quality_mean``) and
        ``subdomains`` / ``boundaries`` ({name: count}) and ``boundary_names`` (the
        names loads and constraint layers accept, :func:`nlfem.loads.boundary_names`).
    """
    from ..loads import boundary_names

    e = edge_lengths(mesh)
    q = radius_ratio(mesh)
    return {
        "nverts": int(mesh.p.shape[1]),
        "nelems": int(mesh.t.shape[1]),
        "h": mesh_size(mesh),
        "edge_min": float(e.min()),
        "edge_max": float(e.max()),
        "volume": float(element_volumes(mesh).sum()),
        "bbox": [mesh.p.min(axis=1).tolist(), mesh.p.max(axis=1).tolist()],
        "quality_min": float(q.min()),
        "quality_mean": float(q.mean()),
        "subdomains": {k: int(len(v)) for k, v in (mesh.subdomains or {}).items()},
        "boundaries": {k: int(len(v)) for k, v in (mesh.boundaries or {}).items()},
        "boundary_names": list(boundary_names(mesh)),
    }
