"""Mesh generators, meshio conversion, result files and mesh measures (no assembly)."""
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
import pytest

from nlfem.app import meshes
from nlfem.app.io import (cost_estimate, mesh_info, read_mesh, vertex_values, write_mesh,
                      write_results, write_summary)

BAD = Path(__file__).resolve().parent / "bad_scenes"


def test_box_sizes():
    m = meshes.box(3)
    assert m.t.shape[1] == 6 * 27
    assert np.isclose(meshes.mesh_size(m), 1 / 3)
    assert np.isclose(meshes.element_volumes(m).sum(), 1.0)
    m = meshes.box(2, size=[2.0, 1.0, 1.0], origin=[-1, 0, 0])
    assert m.t.shape[1] == 6 * 4 * 2 * 2
    assert np.allclose(m.p.min(axis=1), [-1, 0, 0]) and np.allclose(m.p.max(axis=1), [1, 1, 1])


def test_box_pad_and_jitter():
    m = meshes.box(2, pad=1)
    assert set(m.subdomains) == {"body", "layer"}
    vol = meshes.element_volumes(m)
    assert np.isclose(vol[m.subdomains["body"]].sum(), 1.0)
    assert np.isclose(m.p.min(), -0.5) and np.isclose(m.p.max(), 1.5)
    j = meshes.box(3, jitter=0.2)
    assert np.isclose(meshes.element_volumes(j).sum(), 1.0)   # boundary kept
    assert not np.allclose(j.p, meshes.box(3).p)
    assert meshes.radius_ratio(j).min() > 0.1
    with pytest.raises(ValueError, match="pad"):
        meshes.box(2, pad=-1)


def test_box_interface():
    m = meshes.box_interface(4, size=(2, 1, 1), position=0.7, names=("a", "b"))
    assert set(m.subdomains) == {"a", "b"}
    c = m.p[:, m.t].mean(axis=1)
    assert np.all(c[0, m.subdomains["a"]] < 0.7) and np.all(c[0, m.subdomains["b"]] > 0.7)
    vol = meshes.element_volumes(m)
    assert np.isclose(vol[m.subdomains["a"]].sum(), 0.7)
    with pytest.raises(ValueError, match="position"):
        meshes.box_interface(2, position=5.0)


def test_interface_band_matches_plane_distance():
    m = meshes.box_interface(4, size=(2, 1, 1), position=1.0)
    mid = meshes.subdomain_ids(m, ["minus", "plus"])
    f = meshes.interface_facets(m, mid)
    assert np.allclose(m.p[0, m.facets[:, f]], 1.0)
    for delta in (0.2, 0.3):
        # Γ_δ (one definition, as forms.band_elements): a vertex closer than δ to Γ (x = 1)
        band = meshes.interface_band(m, mid, delta)
        assert np.array_equal(band, np.abs(m.p[0, m.t] - 1.0).min(axis=0) < delta)
    d = meshes.distance_to_facets(np.array([[1.5], [0.5], [0.5]]), m, f)
    assert np.isclose(d[0], 0.5)
    # outside the facets laterally: distance to the square's edge
    d = meshes.distance_to_facets(np.array([[1.0], [2.0], [0.5]]), m, f)
    assert np.isclose(d[0], 1.0)


def test_sphere_inclusion(tmp_path):
    pytest.importorskip("gmsh")
    msh = tmp_path / "s.msh"
    m = meshes.sphere_inclusion(h=0.25, radius=0.3, msh_file=msh)
    assert set(m.subdomains) == {"matrix", "inclusion"}
    vol = meshes.element_volumes(m)
    assert np.isclose(vol.sum(), 1.0)
    assert abs(vol[m.subdomains["inclusion"]].sum() / (4 / 3 * np.pi * 0.3 ** 3) - 1) < 0.25
    back = read_mesh(msh)
    assert {k: len(v) for k, v in back.subdomains.items()} == \
        {k: len(v) for k, v in m.subdomains.items()}
    with pytest.raises(ValueError, match="inside the box"):
        meshes.sphere_inclusion(h=0.2, radius=0.6)


def test_reject_hexahedra():
    with pytest.raises(ValueError, match="hexahedron"):
        read_mesh(BAD / "hex.vtk")


def test_reject_surface_mesh():
    m = meshio.Mesh(np.eye(3), [("triangle", np.array([[0, 1, 2]]))])
    with pytest.raises(ValueError, match="no tetrahedra"):
        meshes.from_meshio(m)


def test_reject_degenerate():
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    m = meshio.Mesh(p, [("tetra", np.array([[0, 1, 2, 3]]))])
    with pytest.raises(ValueError, match="degenerate"):
        meshes.from_meshio(m)


def test_missing_and_unreadable(tmp_path, capsys):
    with pytest.raises(FileNotFoundError):
        read_mesh(tmp_path / "nope.msh")
    junk = tmp_path / "junk.msh"
    junk.write_text("not a mesh\n")
    with pytest.raises(ValueError, match="not a readable mesh"):
        read_mesh(junk)
    assert capsys.readouterr().out == ""       # meshio's chatter is suppressed


@pytest.mark.parametrize("suffix", [".msh", ".vtu"])
def test_mesh_round_trip(tmp_path, suffix):
    m = meshes.box_interface(2, names=("soft", "stiff"))
    path = write_mesh(tmp_path / f"bar{suffix}", m)
    back = read_mesh(path)
    assert np.allclose(back.p, m.p) and np.array_equal(back.t, m.t)
    want = {k: sorted(v.tolist()) for k, v in m.subdomains.items()}
    got = {k: sorted(v.tolist()) for k, v in back.subdomains.items()}
    if suffix == ".msh":
        assert got == want
    else:  # names may come back as tag numbers; the partition is the same
        assert sorted(got.values()) == sorted(want.values())


def test_gmsh_boundary_groups(tmp_path):
    """Tagged triangles become skfem boundaries (facet sets)."""
    m = meshes.box(1)
    bf = m.boundary_facets()
    xmin = bf[np.all(np.isclose(m.p[0, m.facets[:, bf]], 0.0), axis=0)]
    cells = [("tetra", m.t.T), ("triangle", m.facets[:, xmin].T)]
    data = {"gmsh:physical": [np.ones(m.t.shape[1], int), np.full(xmin.size, 7)]}
    mm = meshio.Mesh(m.p.T, cells, cell_data=data,
                     field_data={"body": np.array([1, 3]), "left": np.array([7, 2])})
    back = meshes.from_meshio(mm)
    assert set(back.subdomains) == {"body"}
    assert sorted(back.boundaries["left"].tolist()) == sorted(xmin.tolist())


def test_write_results_vtu_and_xdmf(tmp_path):
    from skfem import Basis, ElementTetP2, ElementVector

    m = meshes.box(2)
    b = Basis(m, ElementVector(ElementTetP2()))
    u = np.arange(b.N, dtype=float)
    uv = vertex_values(b, u)
    assert uv.shape == (m.p.shape[1], 3)
    assert np.array_equal(uv[:, 0], u[b.nodal_dofs[0]])
    pdata = {"u": uv}
    cdata = {"material_id": np.zeros(m.t.shape[1], np.int32)}
    vtu = write_results(tmp_path / "r.vtu", m, pdata, cdata)
    r = meshio.read(vtu)
    assert np.allclose(r.point_data["u"], uv)
    assert np.array_equal(r.cell_data["material_id"][0], cdata["material_id"])
    x = write_results(tmp_path / "r.xdmf", m, pdata, cdata)
    root = ET.parse(x).getroot()
    assert {a.get("Name") for a in root.iter("Attribute")} == {"u", "material_id"}
    topo = root.find(".//Topology")
    assert topo.get("TopologyType") == "Tetrahedron"
    with pytest.raises(ValueError, match="format"):
        write_results(tmp_path / "r.vtk", m, pdata, cdata)


def test_summary_json(tmp_path):
    p = write_summary(tmp_path / "s.json", {"a": np.float64(1.5), "b": np.arange(3),
                                            "c": float("nan"), "d": Path("x")})
    assert json.loads(p.read_text()) == {"a": 1.5, "b": [0, 1, 2], "c": None, "d": "x"}


def test_mesh_info_and_cost():
    m = meshes.box_interface(3)
    info = mesh_info(m)
    assert info["nelems"] == m.t.shape[1] and info["subdomains"] == {"minus": 162, "plus": 162}
    assert 0 < info["quality_min"] <= info["quality_mean"] <= 1
    c1, c2 = cost_estimate(m, info["h"]), cost_estimate(m, 2 * info["h"])
    assert c1["ndofs"] == 3 * m.p.shape[1]
    assert c2["nnz_estimate"] >= c1["nnz_estimate"] > 0
    assert cost_estimate(m, info["h"], "P2")["ndofs"] > c1["ndofs"]
    with pytest.raises(ValueError, match="delta"):
        cost_estimate(m, -1.0)


def test_radius_ratio_regular_tet():
    from skfem import MeshTet

    p = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float).T
    m = MeshTet(p, np.array([[0, 1, 2, 3]]).T)
    assert np.isclose(meshes.radius_ratio(m)[0], 1.0)


def test_box_face_elements():
    m = meshes.box(4)
    e = meshes.box_face_elements(m, "xmin", 0.3)
    assert np.all(m.p[0, m.t[:, e]].min(axis=0) < 0.3)
    assert e.size == 6 * 16 * 2    # two cell layers reach x < 0.3
    with pytest.raises(ValueError, match="face"):
        meshes.box_face_elements(m, "left", 0.1)


def test_cost_estimate_is_close_to_the_assembled_nnz():
    import nlfem
    from nlfem.app.study import make_basis

    m = meshes.box(3, pad=3)
    h = meshes.mesh_size(m)
    basis = make_basis(m, "P1")
    for lam, dil in ((1.0, True), (0.5, False)):      # lam == mu: no dilatation form
        K = nlfem.assemble(basis, nlfem.LPS(h, lam, 0.5))
        est = cost_estimate(m, h, "P1", dilatation=dil)["nnz_estimate"]
        assert 0.6 < est / K.nnz < 1.6, (est, K.nnz)
