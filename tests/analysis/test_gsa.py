"""GWA writer and strict reader: round trip, determinism, section validation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gscad.analysis import gsa
from gscad.analysis.loads import eurocode_loads
from gscad.analysis.model import StructuralModel
from gscad.analysis.relax import self_weight_forces
from gscad.errors import ExportError, InputError
from gscad.analysis.relax import ErectedShape
from gscad.materials import Material, Rectangle, Tube

TUBE = Tube(0.0417, 0.0035)
MAT = Material.gfrp()


def _grid(n=5, e=0.0):
    s = np.linspace(0, 4, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    Z = 2.0 - 0.08 * ((X - 2) ** 2 + (Y - 2) ** 2)
    P = np.stack([X, Y, Z], axis=-1)
    lines = [P[i] for i in range(n)] + [P[:, j] for j in range(n)]
    braces = [np.array([P[i, i], P[i + 1, i + 1]]) for i in range(n - 1)]
    border = np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
    fams = [1] * n + [0] * n + [-1] * len(braces)
    return StructuralModel.from_members(lines + braces, TUBE, MAT, supports=border,
                                        kinds=["bar"] * (2 * n) + ["brace"] * len(braces), families=fams,
                                        eccentricity=e, brace_section=Tube(0.03, 0.003))


@pytest.mark.parametrize("e", [0.0, 0.068])
def test_round_trip(tmp_path, e):
    model = _grid(e=e)
    loads = eurocode_loads(model, sk=450.0, vb=26.0, connector_mass=1.16)
    path = gsa.write(model, tmp_path / "m.gwa", loads=loads)
    g = gsa.read(path)
    # nodes: the model's first, bit for bit (layer nodes of eccentric crossings after them)
    xyz = g.node_array()
    np.testing.assert_array_equal(xyz[:model.n_nodes] if e == 0 else xyz[:model.n_nodes][
        np.setdiff1d(np.arange(model.n_nodes), model.crossings)],
        model.nodes if e == 0 else model.nodes[np.setdiff1d(np.arange(model.n_nodes), model.crossings)])
    if e > 0:
        # each crossing: two nodes e apart, joined by a connector released in torsion at one end
        n_extra = len(xyz) - model.n_nodes
        assert n_extra == len(model.crossings)
        conns = [el for el in g.elements.values() if el["group"] == 0]
        assert len(conns) == n_extra
        for el in conns:
            a, b = (xyz[t - 1] for t in el["topo"])
            assert np.linalg.norm(b - a) == pytest.approx(e, rel=1e-12)
            assert el["releases"] == ("FFFFFF", "FFFRFF")
    n_el = model.n_elements + (len(model.crossings) if e > 0 else 0)
    assert len(g.elements) == n_el
    braces = [el for el in g.elements.values() if el["prop"] == 2]
    assert len(braces) == 4 and all(el["releases"] == ("FFFFRR", "FFFRRR") for el in braces)
    assert g.sections[1]["desc"] == "STD CHS 41.7 3.5" and g.sections[2]["desc"] == "STD CHS 30 3"
    # GFRP (nu = E/2G - 1 = 2.57 would be outside the isotropic range): the orthotropic record, fibres
    # along the element x axis, bit for bit
    m = g.materials[1]
    assert m["model"] == "MAT_ELAS_ORTHO" and m["Ex"] == MAT.E and m["Gxy"] == m["Gzx"] == MAT.G
    assert m["rho"] == MAT.density and m["Ey"] == m["Ez"] == MAT.E * gsa.TRANSVERSE[0]
    assert g.units == {q: (u, 1.0) for q, u in gsa._SI.items()}
    # supports
    sup = [k for k, (_, code) in g.nodes.items() if code != "free"]
    assert len(sup) >= len(model.supports) and all(g.nodes[s + 1][1] == "xyz" for s in model.supports)
    # loads: every case, and the G case = gravity on the members + the nodal part
    assert [t["title"] for t in g.load_titles.values()] == [c.name for c in loads.cases]
    sw = self_weight_forces(model)
    for k, case in enumerate(loads.cases, start=1):
        f = g.case_forces(k, len(xyz))[:model.n_nodes]
        if case.kind == "G":
            assert g.gravity[0]["case"] == k and g.gravity[0]["g"] == (0.0, 0.0, -1.0)
            f = f + sw
        np.testing.assert_allclose(f, case.forces, rtol=0, atol=1e-9 * np.abs(case.forces).max())
    # one analysis case per combination with its factors
    case_no = {c.name: i for i, c in enumerate(loads.cases, start=1)}
    assert len(g.analyses) == len(loads.combinations)
    for a, combo in zip(g.analyses.values(), loads.combinations):
        assert a["name"] == combo.name
        assert sorted(a["terms"]) == sorted((f, case_no[n]) for n, f in combo.factors.items())
    assert {c["name"] for c in g.combinations.values()} == {"SLS envelope", "ULS envelope"}


def test_deterministic_bytes(tmp_path):
    model = _grid()
    a = gsa.write(model, tmp_path / "a.gwa").read_bytes()
    b = gsa.write(_grid(), tmp_path / "b.gwa").read_bytes()
    assert a == b and a.endswith(b"END\n")


def test_section_validation():
    assert gsa.validate_section_description(TUBE.gsa_description()) == "STD CHS 41.7 3.5"
    assert gsa.validate_section_description(Rectangle(0.05, 0.02).gsa_description()) == "STD R 20 50"
    for bad in ("STD CHS 41.7", "CHS 41.7 3.5", "STD CHS 41.7 30", "STD%CHS%41.7%3.5", "STD R 0 20"):
        with pytest.raises(ExportError):
            gsa.validate_section_description(bad)


def test_strict_reader(tmp_path):
    model = _grid()
    path = gsa.write(model, tmp_path / "m.gwa")
    text = path.read_text()
    (tmp_path / "trunc.gwa").write_text(text.replace("END\n", ""))
    with pytest.raises(InputError, match="END"):
        gsa.read(tmp_path / "trunc.gwa")
    (tmp_path / "unknown.gwa").write_text(text.replace("END\n", "MEMB.8\t1\nEND\n"))
    with pytest.raises(InputError, match="unknown"):
        gsa.read(tmp_path / "unknown.gwa")
    (tmp_path / "dangling.gwa").write_text(text.replace("EL.4\t1\t\tNO_RGB\tBEAM\t1\t1\t1\t", "EL.4\t1\t\tNO_RGB\tBEAM\t1\t1\t999\t"))
    with pytest.raises(InputError, match="node 999"):
        gsa.read(tmp_path / "dangling.gwa")


def _lines(text, key):
    return [ln for ln in text.splitlines() if ln.startswith(key + "\t")]


def test_every_line_is_the_table_s(tmp_path):
    # the writer formats through RECORDS and the reader parses through it: every written line parses,
    # and formatting the parsed values again gives the same line (one table, no second grammar)
    model = _grid(e=0.068)
    # a clamp on a torsional spring (its own AXIS.1 and PROP_SPR.4) and a pin on a vertical spring
    model.support_kinds[0] = "clamped"
    model.support_springs[0, 3] = 50.0
    model.support_springs[1, 2] = 1e5
    text = gsa.gwa_text(model, loads=eurocode_loads(model, sk=450.0, vb=26.0))
    keys = set()
    for ln, line in enumerate(text.splitlines(), start=1):
        if line.startswith("!"):
            continue
        f = line.split("\t")
        keys.add(f[0])
        values = gsa._parse(f[0], f[1:], ln)
        assert gsa._line(f[0], **values) == line
    assert keys == set(gsa.RECORDS)  # every record of the table is written (and nothing else)


def test_isotropic_material_round_trip(tmp_path):
    # steel-like E, G: nu = E/2G - 1 = 0.2963 is in [0, 0.5): the isotropic record, G = E / (2 (1 + nu))
    steel = Material("S355", E=2.1e11, G=8.1e10, density=7850.0, strength=3.55e8)
    model = StructuralModel.from_members(_grid_lines(), TUBE, steel, supports=_grid_border())
    g = gsa.read(gsa.write(model, tmp_path / "s.gwa"))
    m = g.materials[1]
    assert m["model"] == "MAT_ELAS_ISO" and m["E"] == steel.E and m["rho"] == steel.density
    assert m["nu"] == pytest.approx(2.1e11 / 1.62e11 - 1, rel=1e-15)
    assert m["G"] == steel.G


def test_orthotropic_values_and_their_compliance():
    v = gsa.material_values(MAT)
    ET = MAT.E / 3
    assert (v["Ex"], v["Ey"], v["Ez"]) == (MAT.E, ET, ET)
    assert (v["nuxy"], v["nuyz"], v["nuzx"]) == (0.3, 0.3, pytest.approx(0.1, rel=1e-15))  # 0.3 x E_T / E
    assert v["Gyz"] == pytest.approx(ET / 2.6, rel=1e-15) and v["Gxy"] == v["Gzx"] == MAT.G
    # the reciprocal relation nu_zx / E_z = nu_xz / E_x: the compliance is symmetric
    assert v["nuzx"] / v["Ez"] == pytest.approx(v["nuxy"] / v["Ex"], rel=1e-15)
    with pytest.raises(InputError, match="transverse"):
        gsa.material_values(MAT, (0.0, 0.3, 0.3))


@pytest.mark.parametrize("old,new,match", [
    # the record gscad wrote before: nu = E/2G - 1 = 2.571 is not an isotropic material
    ("MAT_ANAL.1", "MAT_ANAL.1\t1\tMAT_ELAS_ISO\tGFRP\tNO_RGB\t6\t25000000000\t2.5714285714285716\t1850\t0\t"
     "3500000000\t0\t0\t0", "nu = 2.57143 is outside \\[0, 0.5\\)"),
    ("MAT_ANAL.1", "MAT_ANAL.1\t1\tMAT_ELAS_ISO\tGFRP\tNO_RGB\t6\t25000000000\t0.3\t1850\t0\t"
     "3500000000\t0\t0\t0", "not E / \\(2 \\(1 \\+ nu\\)\\)"),
    ("MAT_ANAL.1", "MAT_ANAL.1\t1\tMAT_ELAS_ORTHO\tX\tNO_RGB\t14\t1e10\t1e10\t1e10\t0.9\t0.9\t0.9\t1850\t0\t0\t0\t"
     "1e9\t1e9\t1e9\t0\t0\t0", "not positive definite"),
    ("MAT_ANAL.1", "MAT_ANAL.1\t1\tMAT_ELAS_ORTHO\tX\tNO_RGB\t6\t1e10\t1e10\t1e10\t0.3\t0.3\t0.3\t1850\t0\t0\t0\t"
     "1e9\t1e9\t1e9\t0\t0\t0", "params must be '14'"),
    ("UNIT_DATA.1\tFORCE", "UNIT_DATA.1\tFORCE\tkN\t1", "factor from SI is 0.001"),
    ("NODE.3\t1\t", "NODE.3\t1\t\tNO_RGB\t0\t0\t0\tzyx", "not a restraint code"),
    ("EL.4\t1\t", "EL.4\t1\t\tNO_RGB\tBEAM\t1\t1\t1\t2\t0\t0\tRLS\tFFFRFF\tFFFRFF\t0\t0\t0\t0",
     "xx released at both ends"),
    ("EL.4\t1\t", "EL.4\t1\t\tNO_RGB\tBEAM\t1\t1\t1\t2\t0\t0\tNO_RLS\t0\t0\t0\t0\t0", "fields after"),
    ("PROP_SEC.3\t1", "PROP_SEC.3\t1\tbars\tNO_RGB\tGENERIC\t0\t1\tSTD CHS 41.7\t0\tCENTROID\t0\t0",
     "2 positive dimensions"),
])
def test_strict_reader_refuses_a_bad_record(tmp_path, old, new, match):
    text = gsa.gwa_text(_grid())
    lines = text.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith(old))
    lines[i] = new
    (tmp_path / "bad.gwa").write_text("\n".join(lines) + "\n", encoding="utf-8")
    with pytest.raises(InputError, match=f"line {i + 1}: .*{match}"):
        gsa.read(tmp_path / "bad.gwa")


def test_writer_refuses_a_value_out_of_range():
    with pytest.raises(ExportError, match="nu = 2.57143 is outside"):
        gsa._line("MAT_ANAL.1", num=1, model="MAT_ELAS_ISO", name="GFRP", E=25e9, nu=25 / 7 - 1, rho=1850.0,
                  alpha=0.0, G=3.5e9, damp=0.0)
    with pytest.raises(ExportError, match="needs G"):
        gsa._line("MAT_ANAL.1", num=1, model="MAT_ELAS_ISO", name="GFRP", E=25e9, nu=0.3, rho=1850.0,
                  alpha=0.0, damp=0.0)


def test_units_are_all_given(tmp_path):
    text = gsa.gwa_text(_grid())
    (tmp_path / "u.gwa").write_text(text.replace(_lines(text, "UNIT_DATA.1")[0] + "\n", ""), encoding="utf-8")
    with pytest.raises(InputError, match="UNIT_DATA.1"):
        gsa.read(tmp_path / "u.gwa")


def test_default_axes_and_orientation_angle_closed_form():
    # GSA: a horizontal element along X has z = Z, y = Z x X = Y; a section normal turned by a about x,
    # (0, -sin a, cos a), is reached with the orientation angle +a. A vertical element: y = Y, z = x × y = -X.
    ey, ez = gsa.gsa_default_axes(np.array([[1.0, 0, 0], [0, 0, 1.0]]))
    np.testing.assert_allclose(ey, [[0, 1, 0], [0, 1, 0]], atol=1e-15)
    np.testing.assert_allclose(ez, [[0, 0, 1], [-1, 0, 0]], atol=1e-15)
    a = math.radians(37.0)
    x = np.array([[0.0, 0, 0], [2.0, 0, 0], [0, 0, 3.0]])
    ang = gsa._orientation(x, np.array([[0, 1], [0, 2]]), np.array([[0, -math.sin(a), math.cos(a)], [0, 1.0, 0]]))
    assert ang[0] == pytest.approx(37.0, abs=1e-12)
    assert ang[1] == pytest.approx(-90.0, abs=1e-12)  # vertical: R_z(-90°) turns z = -X to +Y


def _erected_with_directors(model, directors):
    e = model.n_elements
    z = np.zeros(e)
    return ErectedShape(model.nodes.copy(), True, "", 0, 0.0, 1.0, 0, 0, np.zeros(model.n_nodes), z, np.zeros((e, 2)),
                        z, 1.0, z, model.elements, model.element_member, np.ones(e, bool),
                        np.zeros((model.n_nodes, 3)), np.zeros((model.n_nodes, 3)), directors=directors)


def test_local_z_of_a_lath_follows_the_directors_and_the_normal(tmp_path):
    # a rectangular lath section: GSA's local z (depth d of STD R d b) must be the section's n axis
    lath = Rectangle(0.05, 0.01)
    model = StructuralModel.from_members([m for m in _grid_lines()], lath, MAT, supports=_grid_border())
    # 1) the erected directors, as the torsion run leaves them: any unit vectors off the element axis
    rng = np.random.default_rng(3)
    d = rng.normal(size=(model.n_elements, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    g = gsa.read(gsa.write(model, tmp_path / "d.gwa", erected=_erected_with_directors(model, d)))
    for k in range(model.n_elements):
        ax = g.local_axes(k + 1)
        want = d[k] - (d[k] @ ax[0]) * ax[0]
        np.testing.assert_allclose(ax[2], want / np.linalg.norm(want), atol=1e-12)
        np.testing.assert_allclose(np.cross(ax[0], ax[1]), ax[2], atol=1e-12)  # right-handed
    # 2) without directors: the surface normal; on z = 2 - 0.08 r² the exact normal is
    # (0.16 (x - 2), 0.16 (y - 2), 1) / norm. The discrete normal of a node (the cross product of the
    # chords through it, loads.tributary without panels) is central inside, within 0.01° of the exact one;
    # at the border the chords are one-sided, half a pitch (0.5 m) off: 0.16 x 0.5 rad = 4.6°
    g = gsa.read(gsa.write(model, tmp_path / "n.gwa"))
    worst = {True: 0.0, False: 0.0}
    for k, (p, q) in enumerate(model.elements):
        mid = 0.5 * (model.nodes[p] + model.nodes[q])
        n = np.array([0.16 * (mid[0] - 2), 0.16 * (mid[1] - 2), 1.0])
        ax = g.local_axes(k + 1)
        n = n - (n @ ax[0]) * ax[0]
        edge = bool(np.isin(model.nodes[[p, q]], [0.0, 4.0])[:, :2].any())
        worst[edge] = max(worst[edge], math.degrees(math.acos(min(1.0, ax[2] @ n / np.linalg.norm(n)))))
    print("largest angle to the exact normal, deg (border, inside):", worst[True], worst[False])
    assert worst[False] < 0.01 and worst[True] < 4.6


def _grid_lines(n=5):
    s = np.linspace(0, 4, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, 2.0 - 0.08 * ((X - 2) ** 2 + (Y - 2) ** 2)], axis=-1)
    return [P[i] for i in range(n)] + [P[:, j] for j in range(n)]


def _grid_border(n=5):
    s = np.linspace(0, 4, n)
    X, Y = np.meshgrid(s, s, indexing="ij")
    P = np.stack([X, Y, 2.0 - 0.08 * ((X - 2) ** 2 + (Y - 2) ** 2)], axis=-1)
    return np.vstack([P[0], P[-1], P[1:-1, 0], P[1:-1, -1]])
