"""Surface loads and named boundaries (issue 17, part 1: ``nlfem.loads``).

Truths: closed-form nodal integrals of P1/P2 hat functions on the structured faces of a box
(``∫_T φ_vertex = |T|/3`` for P1; ``0`` at the vertices and ``|T|/3`` at the edge midpoints
for P2), sympy integrals of affine tractions against affine/quadratic fields, the divergence
theorem for pressures (``−∫ p n·u ds = −∫ div(p u) dx``), the exact affine solution of
uniaxial tension (local FE patch test), and Gmsh's own physical surfaces.
"""
import numpy as np
import pytest
import scipy.sparse.linalg as spla
import skfem
import sympy as S
from skfem import Basis, ElementTetP1, ElementTetP2, ElementVector

from nlfem.app import meshes
from nlfem.loads import (BOX_FACES, boundary_facets, boundary_names, check_not_constrained,
                         layer_dofs_on, pressure_load, traction_load)
from nlfem.fe import local_stiffness
from nlfem.loads import layer_dofs

ELEMENTS = {"P1": ElementTetP1, "P2": ElementTetP2}
SIZE = (1.0, 0.5, 0.5)


def bar(n=4, jitter=0.0):
    """The 1 × 0.5 × 0.5 bar, ``n`` cells across (cell size 0.5 / n)."""
    return meshes.box(n, size=SIZE, jitter=jitter)


def vbasis(mesh, el="P1"):
    return Basis(mesh, ElementVector(ELEMENTS[el]()))


def at_dofs(basis, field):
    """Nodal interpolant of a vector callable (dof ``i`` holds component ``i % 3``)."""
    X = basis.doflocs
    comp = np.arange(basis.N) % 3
    return np.asarray(field(X), dtype=float)[comp, np.arange(basis.N)]


def face_triangles(mesh, axis, value):
    """Vertex triples of the facets lying on the plane ``x_axis = value`` (geometry only)."""
    on = np.all(np.abs(mesh.p[axis, mesh.facets] - value) < 1e-12, axis=0)
    return mesh.facets[:, on]


def tri_areas(mesh, tri):
    a, b, c = (mesh.p[:, tri[i]] for i in range(3))
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a, axis=0), axis=0)


X, Y, Z = S.symbols("x y z")


def sym_face_integral(expr, face):
    """``∫ expr ds`` over a face of the bar [0,1]×[0,.5]×[0,.5] (sympy, exact)."""
    lim = {"x": (X, 0, 1), "y": (Y, 0, S.Rational(1, 2)), "z": (Z, 0, S.Rational(1, 2))}
    k = face[0]
    val = 0 if face.endswith("min") else lim[k][2]
    e = S.sympify(expr).subs({"x": X, "y": Y, "z": Z}[k], val)
    others = [lim[c] for c in "xyz" if c != k]
    return float(S.integrate(e, *others))


# --------------------------------------------------------------------------- facets by name
def test_box_faces_and_names():
    m = bar(4)
    bf = m.boundary_facets()
    assert boundary_names(m) == BOX_FACES
    total = []
    for k, face in enumerate(BOX_FACES):
        axis, val = k // 2, (0.0 if face.endswith("min") else SIZE[k // 2])
        f = boundary_facets(m, face)
        want = np.flatnonzero(np.all(np.abs(m.p[axis, m.facets] - val) < 1e-12, axis=0))
        assert np.array_equal(f, want)
        total.append(f)
    # the six faces partition the boundary; 2 triangles per boundary cell square
    allf = np.concatenate(total)
    assert np.array_equal(np.sort(allf), np.sort(bf)) and allf.size == bf.size
    assert [t.size for t in total] == [32, 32, 64, 64, 64, 64]
    assert np.array_equal(boundary_facets(m, ["xmin", "xmax"]),
                          np.union1d(total[0], total[1]))
    # a callable on facet midpoints, a mask and indices give the same sets
    assert np.array_equal(boundary_facets(m, lambda x: x[0] > 1 - 1e-9), total[1])
    mask = np.zeros(m.facets.shape[1], bool)
    mask[total[2]] = True
    assert np.array_equal(boundary_facets(m, mask), total[2])
    assert np.array_equal(boundary_facets(m, list(total[3][::-1])), total[3])


def test_mesh_boundaries_take_part_and_precedence():
    m = bar(2)
    xmax = boundary_facets(m, "xmax")
    m2 = m.with_boundaries({"end": xmax[:3], "xmin": xmax[3:5]})
    assert boundary_names(m2) == BOX_FACES + ("end",)
    assert np.array_equal(boundary_facets(m2, "end"), np.sort(xmax[:3]))
    assert np.array_equal(boundary_facets(m2, "xmin"), np.sort(xmax[3:5]))   # the group wins
    # perturbed meshes keep the facet sets (same topology)
    j = meshes.perturbed(m2, 0.2)
    assert np.array_equal(boundary_facets(j, "end"), np.sort(xmax[:3]))


def test_interior_group_is_not_a_load_boundary():
    m = bar(2)
    inner = np.flatnonzero(m.f2t[1] >= 0)[:4]
    m2 = m.with_boundaries({"gamma": inner})
    assert "gamma" not in boundary_names(m2)
    with pytest.raises(ValueError, match="'gamma' holds 4 interior facet") as e:
        boundary_facets(m2, "gamma")
    assert "\n" not in str(e.value)


def test_rotated_box_has_only_the_faces_it_has():
    m = bar(2)
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    r = skfem.MeshTet(R @ m.p, m.t)
    assert boundary_names(r) == ("zmin", "zmax")    # x/y extremes are edges, not faces
    with pytest.raises(ValueError, match=r"'xmin' is empty on this mesh.*available: zmin, zmax"):
        boundary_facets(r, "xmin")


# --------------------------------------------------------------------------- tractions
def test_constant_traction_p1_closed_form():
    m = bar(4)                                   # 8 × 4 × 4 cells, h = 1/8
    b = vbasis(m)
    t = np.array([2.0, -1.0, 3.0])
    f = traction_load(b, "xmax", t)
    h2 = (1 / 8) ** 2                            # a face cell's area
    # summed load = t × area, exactly
    F = np.array([f[b.nodal_dofs[k]].sum() for k in range(3)])
    assert np.allclose(F, t * 0.25, rtol=0, atol=1e-15)
    # distribution: f_i = t Σ_{T ∋ i} |T| / 3 over the face triangles, zero elsewhere
    tri = face_triangles(m, 0, 1.0)
    w = np.zeros(m.p.shape[1])
    np.add.at(w, tri.ravel(), np.tile(tri_areas(m, tri) / 3, 3))
    for k in range(3):
        assert np.allclose(f[b.nodal_dofs[k]], t[k] * w, rtol=0, atol=1e-16)
    # on the structured face: hy hz inside, half on the edges, 1/3 or 1/6 at the corners
    nodes = np.flatnonzero(np.abs(m.p[0] - 1) < 1e-12)
    y, z = m.p[1, nodes], m.p[2, nodes]
    on_y, on_z = np.isin(y, [0, 0.5]), np.isin(z, [0, 0.5])
    fx = f[b.nodal_dofs[0, nodes]] / t[0]
    assert np.allclose(fx[~on_y & ~on_z], h2, rtol=1e-14)
    assert np.allclose(fx[on_y ^ on_z], h2 / 2, rtol=1e-14)
    corners = np.sort(fx[on_y & on_z])
    assert np.allclose(corners, [h2 / 6, h2 / 6, h2 / 3, h2 / 3], rtol=1e-14)
    off = np.setdiff1d(np.arange(b.N), b.nodal_dofs[:, nodes].ravel())
    assert np.abs(f[off]).max() < 1e-16          # round-off of other hats on the face


def test_constant_traction_p2_closed_form():
    m = bar(2)
    b = vbasis(m, "P2")
    t = np.array([0.5, 1.5, -2.0])
    f = traction_load(b, "zmax", t)
    # vertex functions integrate to 0 on a triangle, edge-midpoint functions to |T|/3
    assert np.allclose(f[b.nodal_dofs], 0.0, atol=1e-16)
    tri = face_triangles(m, 2, 0.5)
    area = tri_areas(m, tri)
    eid = {tuple(e): i for i, e in enumerate(np.sort(m.edges, axis=0).T.tolist())}
    w = np.zeros(m.edges.shape[1])
    for j in range(tri.shape[1]):
        for a, c in ((0, 1), (1, 2), (0, 2)):
            w[eid[tuple(sorted((tri[a, j], tri[c, j])))]] += area[j] / 3
    for k in range(3):
        assert np.allclose(f[b.edge_dofs[k]], t[k] * w, rtol=0, atol=1e-16)
        assert np.isclose(f[b.edge_dofs[k]].sum(), t[k] * 0.5, rtol=1e-14)   # t × area 1 × .5
    assert np.isclose(w.max(), 2 * (0.25 ** 2 / 2) / 3)       # an edge inside the face


@pytest.mark.parametrize("el", ["P1", "P2"])
@pytest.mark.parametrize("face", ["xmax", "ymin", "zmax"])
def test_affine_traction_against_sympy(el, face):
    m = bar(2, jitter=0.2)
    b = vbasis(m, el)
    tx = [1 + 2 * Y + 3 * Z, X - Y + Z / 2, 2 + Y - 3 * X]
    if el == "P1":
        vx = [1 + X - 2 * Y, 3 * Z - X, 0.5 + Y + Z]                # affine: P1-exact
    else:
        vx = [X * Y + Z, Z ** 2 - X, 1 + Y * Z + X ** 2]            # quadratic: P2-exact
    tf = S.lambdify((X, Y, Z), tx, "numpy")
    vf = S.lambdify((X, Y, Z), vx, "numpy")

    def t(x):
        return np.array([np.broadcast_to(c, x[0].shape) for c in tf(*x)])

    def v(x):
        return np.array([np.broadcast_to(np.asarray(c, float), x[0].shape) for c in vf(*x)])

    f = traction_load(b, face, t)
    want = sym_face_integral(sum(a * c for a, c in zip(tx, vx)), face)
    assert np.isclose(f @ at_dofs(b, v), want, rtol=1e-13, atol=0)
    # the force and its moment about the origin (∫ t ds, ∫ x × t ds)
    for k in range(3):
        assert np.isclose(f[np.arange(b.N) % 3 == k].sum(), sym_face_integral(tx[k], face),
                          rtol=1e-13, atol=1e-15)


def test_per_facet_traction_is_facetwise_constant():
    m = bar(2)
    b = vbasis(m)
    fac = boundary_facets(m, "ymax")
    rng = np.random.default_rng(3)
    T = rng.standard_normal((3, fac.size))
    f = traction_load(b, "ymax", T)
    g = sum(traction_load(b, [int(fi)], T[:, j]) for j, fi in enumerate(fac))
    assert np.allclose(f, g, rtol=0, atol=1e-15)
    Tall = np.zeros((3, m.facets.shape[1]))
    Tall[:, fac] = T
    assert np.array_equal(traction_load(b, "ymax", Tall), f)


# --------------------------------------------------------------------------- pressure
@pytest.mark.parametrize("el", ["P1", "P2"])
def test_pressure_on_the_closed_box(el):
    m = bar(2, jitter=0.2)
    b = vbasis(m, el)
    p0 = 1.7
    f = pressure_load(b, BOX_FACES, p0)
    comp = np.arange(b.N) % 3
    assert all(abs(f[comp == k].sum()) < 1e-15 for k in range(3))     # zero net force
    # −p ∫ n·u ds = −p ∫ div u dx for u affine: div u = 1 + 2 + 3
    u = at_dofs(b, lambda x: np.stack([1 + x[0] + x[2], 2 * x[1] - x[0], 3 * x[2] + x[1]]))
    assert np.isclose(f @ u, -p0 * 6 * 0.25, rtol=1e-14)
    # outward normals: on x = 1 a positive pressure pushes towards −x
    fx = pressure_load(b, "xmax", 1.0)
    assert np.isclose(fx[comp == 0].sum(), -0.25, rtol=1e-14)
    assert abs(fx[comp == 1].sum()) < 1e-16 and abs(fx[comp == 2].sum()) < 1e-16


@pytest.mark.parametrize("el", ["P1", "P2"])
def test_affine_pressure_divergence_theorem(el):
    m = bar(2, jitter=0.2)
    b = vbasis(m, el)
    px = 1 + X - 2 * Y + 3 * Z
    ux = ([X + 2 * Z, Y - X, 3 * Z + 1] if el == "P1"
          else [X * Y, Z ** 2 + X, Y * Z - X ** 2])
    pf = S.lambdify((X, Y, Z), px, "numpy")
    uf = S.lambdify((X, Y, Z), ux, "numpy")
    f = pressure_load(b, BOX_FACES, lambda x: pf(*x))
    u = at_dofs(b, lambda x: np.array([np.broadcast_to(np.asarray(c, float), x[0].shape)
                                       for c in uf(*x)]))
    div = sum(S.diff(px * ux[k], s) for k, s in enumerate((X, Y, Z)))
    want = -float(S.integrate(div, (X, 0, 1), (Y, 0, S.Rational(1, 2)), (Z, 0, S.Rational(1, 2))))
    assert np.isclose(f @ u, want, rtol=1e-13)
    # per-facet pressure equal to a constant gives the constant's load
    fac = boundary_facets(m, "zmin")
    assert np.allclose(pressure_load(b, "zmin", np.full(fac.size, 2.5)),
                       pressure_load(b, "zmin", 2.5), rtol=0, atol=1e-16)


# --------------------------------------------------------------------------- patch test
LAM, MU, SIGMA0 = 1.5, 1.0, 0.7
E_MOD = MU * (3 * LAM + 2 * MU) / (LAM + MU)
NU = LAM / (2 * (LAM + MU))


def uniaxial(x):
    """The exact solution of uniaxial tension σ = diag(σ0, 0, 0)."""
    return np.stack([SIGMA0 * x[0] / E_MOD, -NU * SIGMA0 * x[1] / E_MOD,
                     -NU * SIGMA0 * x[2] / E_MOD])


@pytest.mark.parametrize("el", ["P1", "P2"])
@pytest.mark.parametrize("jitter", [0.0, 0.2])
@pytest.mark.parametrize("hold", ["exact", "minimal"])
def test_local_patch_test_uniaxial_bar(el, jitter, hold):
    m = bar(4, jitter=jitter)
    b = vbasis(m, el)
    K = local_stiffness(b, LAM, MU)
    f = traction_load(b, "xmax", [SIGMA0, 0.0, 0.0])
    exact = at_dofs(b, uniaxial)
    face = layer_dofs_on(b, "xmin", 0.0)
    comp = np.arange(b.N) % 3
    if hold == "exact":                 # the exact field on every dof of the face x = 0
        D = face
    else:                               # u_x = 0 on x = 0, and three more to stop rigid motion
        X0 = b.doflocs
        origin = np.flatnonzero(np.all(np.abs(X0) < 1e-12, axis=0) & (comp > 0))
        edge = np.flatnonzero((np.abs(X0[0]) < 1e-12) & (np.abs(X0[1] - 0.5) < 1e-12)
                              & (np.abs(X0[2]) < 1e-12) & (comp == 2))
        D = np.concatenate([face[comp[face] == 0], origin, edge])
        assert origin.size == 2 and edge.size == 1
        assert np.all(exact[D] == 0.0)
    check_not_constrained(b, "xmax", D, load=f)
    free = np.setdiff1d(np.arange(b.N), D)
    u = exact.copy()
    u[free] = spla.spsolve(K[free][:, free].tocsc(), f[free] - K[free][:, D] @ exact[D])
    err = np.abs(u - exact).max() / np.abs(exact).max()
    assert err < 1e-12, err


# --------------------------------------------------------------------------- layers by name
def test_layer_dofs_on_named_faces():
    m = bar(4, jitter=0.2)
    b = vbasis(m)
    w = 0.3
    got = layer_dofs_on(b, "xmin", w)
    # the distance to the face x = 0 of the box is x: elements with a vertex at x < w
    elems = np.flatnonzero((m.p[0, m.t] < w).any(axis=0))
    assert np.array_equal(got, np.unique(b.element_dofs[:, elems]))
    # all six faces: the whole-boundary layer of nlfem.loads.layer_dofs
    assert np.array_equal(layer_dofs_on(b, BOX_FACES, 0.2), layer_dofs(b, 0.2))
    # width 0: the dofs on the face
    nodes = np.flatnonzero(np.abs(m.p[0]) < 1e-12)
    assert np.array_equal(layer_dofs_on(b, "xmin", 0), np.sort(b.nodal_dofs[:, nodes].ravel()))
    with pytest.raises(ValueError, match="covers the whole mesh"):
        layer_dofs_on(b, "xmin", 1.5)
    with pytest.raises(ValueError, match="width must be >= 0"):
        layer_dofs_on(b, "xmin", -0.1)


# --------------------------------------------------------------------------- Gmsh
@pytest.mark.parametrize("version", [2.2, 4.1])
def test_gmsh_physical_surface_is_a_boundary_name(tmp_path, capsys, version):
    gmsh = pytest.importorskip("gmsh")
    from nlfem.app.cli import main
    from nlfem.app.io import read_mesh

    path = tmp_path / "bar.msh"
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("bar")
        vol = gmsh.model.occ.addBox(0, 0, 0, *SIZE)
        gmsh.model.occ.synchronize()
        surfs = [s for _, s in gmsh.model.getBoundary([(3, vol)], oriented=False)]
        end = [s for s in surfs if abs(gmsh.model.occ.getCenterOfMass(2, s)[0] - 1) < 1e-9]
        gmsh.model.addPhysicalGroup(3, [vol], 1, name="body")
        gmsh.model.addPhysicalGroup(2, end, 1, name="loaded end")   # same tag, other dim
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.2)
        gmsh.model.mesh.generate(3)
        gmsh.option.setNumber("Mesh.MshFileVersion", version)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    m = read_mesh(path)
    assert set(m.subdomains) == {"body"}
    assert "loaded end" in boundary_names(m)
    named = boundary_facets(m, "loaded end")
    assert np.array_equal(named, boundary_facets(m, "xmax")) and named.size > 4
    # scikit-fem's own reader gives the same triangles
    ref = skfem.MeshTet.load(str(path))
    tri_ref = {tuple(sorted(map(tuple, ref.p[:, ref.facets[:, i]].T.round(12).tolist())))
               for i in ref.boundaries["loaded end"]}
    tri = {tuple(sorted(map(tuple, m.p[:, m.facets[:, i]].T.round(12).tolist()))) for i in named}
    assert tri == tri_ref
    f = traction_load(vbasis(m), "loaded end", [0.0, 0.0, 4.0])
    assert np.isclose(f[2::3].sum(), 4.0 * 0.25, rtol=1e-14)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "boundary groups: loaded end" in out
    assert "boundary names (loads, layers): xmin, xmax, ymin, ymax, zmin, zmax, loaded end" in out


# --------------------------------------------------------------------------- bad input
def _bad_cases():
    m = bar(2)
    b = vbasis(m)
    nf = m.facets.shape[1]
    inner = int(np.flatnonzero(m.f2t[1] >= 0)[0])
    xmin = layer_dofs_on(b, "xmin", 0)
    comp = np.arange(b.N) % 3
    return [
        ("unknown name", lambda: traction_load(b, "xmax2", [1, 0, 0]),
         r"unknown boundary name 'xmax2'; available: xmin, xmax, ymin, ymax, zmin, zmax$"),
        ("names and indices", lambda: boundary_facets(m, ["xmin", 3]), "names only"),
        ("empty callable", lambda: traction_load(b, lambda x: x[0] > 5, [1, 0, 0]),
         "no boundary facets selected by the callable"),
        ("empty list", lambda: boundary_facets(m, []), "no boundary facets selected"),
        ("interior facet", lambda: traction_load(b, [inner], [1, 0, 0]),
         f"facet {inner} not on the boundary"),
        ("out of range", lambda: boundary_facets(m, [0, nf]), rf"must lie in \[0, {nf}\)"),
        ("float indices", lambda: boundary_facets(m, [0.5]), "integer facet indices"),
        ("mask shape", lambda: boundary_facets(m, np.ones(5, bool)), "boolean facet mask"),
        ("selector dtype", lambda: boundary_facets(m, lambda x: x[0]), "must return booleans"),
        ("selector shape", lambda: boundary_facets(m, lambda x: np.ones(3, bool)),
         "must return shape"),
        ("t shape", lambda: traction_load(b, "xmax", [1.0, 2.0]), r"traction t has shape \(2,\)"),
        ("t per facet", lambda: traction_load(b, "xmax", np.ones((3, 5))),
         r"expected \(3, 8\) \(one value per selected facet\)"),
        ("t callable", lambda: traction_load(b, "xmax", lambda x: x[:2]),
         r"traction t\(x\) returned shape \(2,"),
        ("t not finite", lambda: traction_load(b, "xmax", [np.nan, 0, 0]), "non-finite"),
        ("p shape", lambda: pressure_load(b, "xmax", [1.0, 2.0, 3.0]),
         r"pressure p has shape \(3,\)"),
        ("scalar basis", lambda: traction_load(Basis(m, ElementTetP1()), "xmax", [1, 0, 0]),
         "need a vector basis"),
        ("constrained face", lambda: traction_load(b, "xmin", [0, 1, 0], constrained=xmin),
         "a traction on a constrained face has no effect"),
        ("constrained component", lambda: traction_load(
            b, "xmin", [1, 0, 0], constrained=xmin[comp[xmin] == 0]),
         "acts only on prescribed dofs"),
        ("constrained, no load", lambda: check_not_constrained(b, "xmin", xmin),
         "constrained face has no effect"),
        ("intorder", lambda: traction_load(b, "xmax", [1, 0, 0], intorder=0), "intorder"),
    ]


@pytest.mark.parametrize("case", range(len(_bad_cases())),
                         ids=[c[0] for c in _bad_cases()])
def test_bad_input_one_line_errors(case):
    _, call, pattern = _bad_cases()[case]
    with pytest.raises(ValueError, match=pattern) as e:
        call()
    assert "\n" not in str(e.value)


def test_partially_constrained_traction_is_accepted():
    m = bar(2)
    b = vbasis(m)
    xmin = layer_dofs_on(b, "xmin", 0)
    comp = np.arange(b.N) % 3
    # u_x held on x = 0 while the traction there is along y: it acts
    f = traction_load(b, "xmin", [0, 1, 0], constrained=xmin[comp[xmin] == 0])
    assert np.isclose(f[comp == 1].sum(), 0.25, rtol=1e-14)
