"""Tests of gscad._schema: every JSON file gscad reads is validated (issue 16).

Valid files of each format are made here (a small compass net on a 4 x 4 m dome patch, its trim, its
fabrication folder, its structural model, its surface), then damaged: a key dropped or renamed, an
array reshaped, NaN / inf / null / a wrong type put in, the text truncated, random bytes, non-UTF-8.
Every damaged file must give an InputError naming the file, from the loader and from the command line
(exit code 2, one line "gscad: error: ...", nothing written), never another exception or an output.
"""

from __future__ import annotations

import copy
import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gscad
from gscad import _schema
from gscad.analysis import StructuralModel
from gscad.cli import main
from gscad.cli.surface import load_surface
from gscad.compass import GuideCurves, compass_mesh
from gscad.compass.grid import Grid, TrimmedGrid
from gscad.errors import InputError
from gscad.stages import FabricationResult
from gscad.surfaces.cutting import Plane
from gscad.surfaces.surface import Surface

SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict:
    """{format: (schema, valid decoded JSON)} and the paths of the valid files."""
    d = tmp_path_factory.mktemp("valid")
    x, y = np.meshgrid(np.linspace(0, 4, 4), np.linspace(0, 4, 4), indexing="ij")
    srf = Surface.from_poles(np.stack([x, y, 1.0 - 0.08 * ((x - 2) ** 2 + (y - 2) ** 2)], -1))
    grid = compass_mesh(srf, GuideCurves.geodesic(srf, (0.5, 0.5), 0.3), 0.8)
    trimmed = grid.trim(Plane(z=0.6))
    fab = gscad.fabrication.fabricate(trimmed, bracing="a", stock=6.0)
    fab.export(d / "fab", step=False, gltf=False)
    model = StructuralModel.from_grid(trimmed, gscad.Tube(0.0417, 0.0035), gscad.Material.gfrp())
    paths = {"grid": grid.save_json(d / "grid.json"), "trimmed": trimmed.save_json(d / "trimmed.json"),
             "cutting_list": d / "fab" / "cutting_list.json", "bracing": d / "fab" / "bracing.json",
             "model": model.save(d / "model.json"), "surface": d / "surface.json"}
    (d / "surface.json").write_text(json.dumps(srf.to_dict()))
    schemas = {"grid": _schema.GRID, "trimmed": _schema.TRIMMED_GRID, "cutting_list": _schema.CUTTING_LIST,
               "bracing": _schema.BRACING, "model": _schema.STRUCTURAL_MODEL, "surface": _schema.SURFACE_FILE}
    return {k: (schemas[k], json.loads(Path(p).read_text()), Path(p)) for k, p in paths.items()}


def _load(kind: str, path: Path, folder: Path):
    """The reader of each format (the fabrication folder's files through FabricationResult.load)."""
    if kind == "grid":
        return Grid.load_json(path)
    if kind == "trimmed":
        return TrimmedGrid.load_json(path)
    if kind == "model":
        return StructuralModel.load(path)
    if kind == "surface":
        return load_surface(str(path))
    return FabricationResult.load(folder)


def test_the_valid_files_load(files):
    for kind, (schema, data, path) in files.items():
        _schema.check(data, schema, str(path))  # the writers' output satisfies its schema
        assert _load(kind, path, path.parent) is not None


def test_files_without_the_format_key_still_load(files, tmp_path):
    """Files written before the version key existed (same content, no "format" / "version")."""
    for kind, (_, data, path) in files.items():
        old = {k: v for k, v in data.items() if k not in ("format", "version")}
        if kind == "trimmed":
            old["grid"] = {k: v for k, v in old["grid"].items() if k != "format"}
        folder = tmp_path / kind
        folder.mkdir()
        target = folder / path.name
        target.write_text(json.dumps(old))
        if kind == "cutting_list":  # the folder also needs its bracing.json
            (folder / "bracing.json").write_text(json.dumps(files["bracing"][1]))
        if kind == "bracing":
            (folder / "cutting_list.json").write_text(json.dumps(files["cutting_list"][1]))
        assert _load(kind, target, folder) is not None


# ---------------------------------------------------------------------------------------------- damage
def _sites(value, f: _schema.F, path: tuple, out: list) -> None:
    """Every (path, field spec, value) a mutation can hit, walking the schema with the data."""
    out.append((path, f, value))
    if value is None:
        return
    if f.kind == "object" and isinstance(value, dict):
        for key, sub in f.schema.fields.items():
            if key in value:
                _sites(value[key], sub, path + (key,), out)
    elif f.kind == "list" and isinstance(value, list):
        for i, v in enumerate(value):
            _sites(v, f.item, path + (i,), out)


def _get(tree, path):
    for p in path:
        tree = tree[p]
    return tree


def _flat_positions(a, pos=()):
    if isinstance(a, list):
        for i, v in enumerate(a):
            yield from _flat_positions(v, pos + (i,))
    else:
        yield pos


def _number_leaf(tree, pos=()):
    """The path of the first number inside a free-form object, or None."""
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) if isinstance(tree, list) else ()
    for k, v in items:
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return pos + (k,)
        found = _number_leaf(v, pos + (k,))
        if found is not None:
            return found
    return None


def _mutations(site, kind: str) -> list:
    """The damages that must make the file invalid at this site, as (name, function(tree) -> None)."""
    path, f, value = site
    muts = []

    def put(v):
        def do(tree):
            if path:
                _get(tree, path[:-1])[path[-1]] = v
            else:
                tree.clear()
                tree["x"] = v
        return do

    if path and isinstance(path[-1], str):
        key = path[-1]
        if f.required:
            muts.append(("drop " + key, lambda t: _get(t, path[:-1]).pop(key)))
        muts.append(("rename " + key, lambda t: _get(t, path[:-1]).__setitem__(key + "_", _get(t, path[:-1]).pop(key))))
    if f.kind == "any":
        return muts
    if f.kind != "str" or f.choices is not None:  # a free string field takes any text
        muts.append(("wrong type (string)", put("some text")))
    if f.kind not in ("dict", "record", "object", "list", "array"):
        muts.append(("wrong type (list)", put([])))
    if value is None:
        return muts
    if f.kind == "number" or f.kind == "int":
        muts += [("NaN", put(math.nan)), ("inf", put(math.inf)), ("-inf", put(-math.inf))]
        if not f.nullable:
            muts.append(("null", put(None)))
    if f.kind == "str":
        muts.append(("number for a string", put(3)))
    if f.kind == "dict" and isinstance(value, dict):  # free objects (info, guide parameters, cutting): no NaN
        leaf = _number_leaf(value)
        if leaf is not None:
            def nan_inside(t, leaf=leaf):
                a = _get(t, path + leaf[:-1])
                a[leaf[-1]] = math.nan
            muts.append(("NaN inside " + "/".join(map(str, leaf)), nan_inside))
    if f.kind == "record":
        for k, v in value.items():
            if not isinstance(v, str):
                muts.append((f"NaN in {k}", lambda t, k=k: _get(t, path).__setitem__(k, math.nan)))
    if f.kind == "array" and value:
        positions = list(_flat_positions(value))
        pos = positions[len(positions) // 2]

        def at(v, pos=pos):
            def do(tree):
                a = _get(tree, path)
                for p in pos[:-1]:
                    a = a[p]
                a[pos[-1]] = v
            return do

        muts += [("inf in array", at(math.inf)), ("-inf in array", at(-math.inf)),
                 ("string in array", at("1.0")), ("true in array", at(True))]
        if f.dtype == "int":
            muts += [("float in int array", at(1.5)), ("NaN in int array", at(math.nan))]
        elif not f.nan or kind in ("grid", "trimmed"):  # a grid node's NaN must match its status (all valid here)
            muts += [("NaN in array", at(math.nan)), ("null in array", at(None))]
        muts.append(("reshape: one more dimension", put([[v] for v in value] if not isinstance(value[0], list)
                                                          else [[w] for w in value])))
        if isinstance(value[0], list):
            muts.append(("reshape: flattened", put(np.array(value, dtype=object).ravel().tolist())))
    return muts


def _corrupted(files, kind, data_choice):
    schema, data, path = files[kind]
    sites: list = []
    _sites(data, _schema.F("object", schema=schema), (), sites)
    options = [(site, m) for site in sites for m in _mutations(site, kind)]
    (site, (name, fn)) = data_choice(options)
    bad = copy.deepcopy(data)
    fn(bad)
    return json.dumps(bad, allow_nan=True).encode(), f"{name} at {'/'.join(map(str, site[0]))}"


def _text_damage(files, kind, draw):
    raw = files[kind][2].read_bytes()
    how = draw(st.sampled_from(["truncate", "random bytes", "non-utf8", "empty"]))
    if how == "truncate":
        n = draw(st.integers(1, len(raw) - 2))
        return raw[:n], f"truncated at {n}"
    if how == "random bytes":
        return draw(st.binary(min_size=0, max_size=64)), "random bytes"
    if how == "non-utf8":
        n = draw(st.integers(1, len(raw) - 2))
        return raw[:n] + b"\xff\xfe" + raw[n:], f"non-UTF-8 at {n}"
    return b"", "empty"


KINDS = ["grid", "trimmed", "cutting_list", "bracing", "model", "surface"]


def _write_case(kind: str, blob: bytes, files) -> tuple[Path, Path]:
    """The damaged file in a fresh folder (for the fabrication folder: with its other file intact)."""
    folder = Path(tempfile.mkdtemp(prefix="gscad-schema-"))
    path = folder / files[kind][2].name
    path.write_bytes(blob)
    if kind == "cutting_list":
        (folder / "bracing.json").write_bytes(files["bracing"][2].read_bytes())
    if kind == "bracing":
        (folder / "cutting_list.json").write_bytes(files["cutting_list"][2].read_bytes())
    return path, folder


def _expect_input_error(kind, blob, what, files):
    path, folder = _write_case(kind, blob, files)
    with pytest.raises(InputError) as info:
        _load(kind, path, folder)
    msg = str(info.value)
    name = str(folder if kind == "cutting_list" and "does not exist" in msg else path)
    assert name in msg or str(folder) in msg, (what, msg)
    return path, folder


@pytest.mark.parametrize("kind", KINDS)
@SETTINGS
@given(data=st.data())
def test_damaged_file_is_an_input_error(files, kind, data):
    if data.draw(st.booleans()):
        blob, what = _corrupted(files, kind, lambda opts: data.draw(st.sampled_from(opts)))
    else:
        blob, what = _text_damage(files, kind, data.draw)
    _expect_input_error(kind, blob, what, files)


def _cli(capsys, args: list[str], out: Path) -> None:
    capsys.readouterr()
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, (args, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("gscad: error: "), err
    assert not out.exists() or not any(out.iterdir()), list(out.iterdir())


@pytest.mark.parametrize("command", ["fabricate", "analyse"])
@settings(max_examples=25, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_cli_refuses_a_damaged_grid(files, capsys, command, data):
    if data.draw(st.booleans()):
        blob, what = _corrupted(files, "trimmed", lambda opts: data.draw(st.sampled_from(opts)))
    else:
        blob, what = _text_damage(files, "trimmed", data.draw)
    path, folder = _write_case("trimmed", blob, files)
    _cli(capsys, [command, str(path), "--out", str(folder / "out")], folder / "out")


@settings(max_examples=20, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_cli_analyse_refuses_a_damaged_fabrication_folder(files, capsys, data):
    kind = data.draw(st.sampled_from(["cutting_list", "bracing"]))
    if data.draw(st.booleans()):
        blob, what = _corrupted(files, kind, lambda opts: data.draw(st.sampled_from(opts)))
    else:
        blob, what = _text_damage(files, kind, data.draw)
    _, folder = _write_case(kind, blob, files)
    out = folder / "out"
    _cli(capsys, ["analyse", str(files["trimmed"][2]), "--fabrication", str(folder), "--out", str(out)], out)


# ---------------------------------------------------------------------------------------------- the catalogue
def test_catalogue_cases(files, tmp_path, capsys):
    """The cases of issue 16, each an InputError naming the file and the field."""
    data = files["trimmed"][1]
    cases = {}
    bad = copy.deepcopy(data)
    bad["supports"][0][2] = math.nan  # a support's z set to NaN: fabricate wrote rows of nan anchors
    cases["support_nan"] = (bad, "field 'supports' must be finite numbers")
    bad = copy.deepcopy(data)
    ni, nj = bad["grid"]["shape"]
    bad["grid"]["shape"] = [ni + 1, nj]  # shape off by one: numpy's reshape ValueError
    cases["shape_off_by_one"] = (bad, f"field 'grid.nodes' must be ({ni + 1}, {nj}, 3) numbers, got shape ({ni}, {nj}, 3)")
    bad = copy.deepcopy(data)
    del bad["bars"]
    cases["no_bars"] = (bad, "missing key 'bars'")
    bad = copy.deepcopy(data)
    bad["support_bar"][0] = len(bad["bars"])  # IndexError in fabricate
    cases["support_bar_out_of_range"] = (bad, "field 'support_bar' must be <")
    bad = copy.deepcopy(data)
    bad["bars"][0]["points"][1][0] = math.nan  # scipy's "`x` must contain only finite values"
    cases["bar_point_nan"] = (bad, "field 'bars[0].points' must be finite numbers")
    for name, (tree, expect) in cases.items():
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(tree, allow_nan=True))
        with pytest.raises(InputError, match="^" + str(path).replace(".", r"\.") + ": ") as info:
            TrimmedGrid.load_json(path)
        assert expect in str(info.value), str(info.value)
        _cli(capsys, ["fabricate", str(path), "--out", str(tmp_path / "out")], tmp_path / "out")
    bad = copy.deepcopy(data)
    i, j = next((i, j) for i, row in enumerate(bad["status"]) for j, c in enumerate(row) if c <= 1)
    bad["grid"]["status"][i][j] = 3  # the grid lost a node the trim keeps
    path = tmp_path / "status.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(InputError, match=rf"field 'status' keeps node \({i}, {j}\)"):
        TrimmedGrid.load_json(path)
    bad = copy.deepcopy(data)
    del bad["cutting"]["point"]  # a plane without its point: refused, not kept as a plain dict
    path = tmp_path / "cutting.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(InputError, match="field 'cutting'"):
        TrimmedGrid.load_json(path)
    path = tmp_path / "bytes.json"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(InputError, match="is not UTF-8 text"):
        TrimmedGrid.load_json(path)
    # a grid's NaN nodes are allowed exactly where the status says "no node"
    g = copy.deepcopy(files["grid"][1])
    g["nodes"][0][0] = [None, None, None]
    g["uv"][0][0] = [None, None]
    path = tmp_path / "grid_nan.json"
    path.write_text(json.dumps(g))
    with pytest.raises(InputError, match=r"field 'nodes' must be finite numbers at node \(0, 0\)"):
        Grid.load_json(path)
    g["status"][0][0] = 3  # CIRCLE_MISSES: now a missing node, and the file is valid
    path.write_text(json.dumps(g))
    assert not Grid.load_json(path).valid[0, 0]


def test_newer_or_other_format_is_refused(files, tmp_path):
    for kind in ("grid", "trimmed", "model"):
        data = copy.deepcopy(files[kind][1])
        base = data["format"].rpartition("/")[0]
        for fmt, expect in ((base + "/2", "a version this gscad does not read"), ("gscad.other/1", "is not a")):
            data["format"] = fmt
            path = tmp_path / f"{kind}.json"
            path.write_text(json.dumps(data))
            with pytest.raises(InputError, match=expect):
                _load(kind, path, tmp_path)


def test_erected_shape_schema_matches_the_writer():
    # ErectedShape.to_dict (analysis/erected.json) against its schema: every field the writer puts in is
    # declared (unknown keys are refused), section_forces (e, 2, 6) checked against the elements; a result
    # saved before the section forces existed is still valid
    from gscad.analysis import relax

    x = np.linspace(0.0, 1.0, 5)
    model = StructuralModel.from_members([np.c_[x, 0 * x, 0 * x]], gscad.Tube(0.01, 0.001), gscad.Material.gfrp(),
                                         supports=[[0, 0, 0]], support_kind="clamped")
    loads = np.zeros((5, 3))
    loads[-1, 2] = -1.0
    data = json.loads(json.dumps(relax(model, loads=loads).to_dict()))
    out = _schema.check(data, _schema.ERECTED_SHAPE, "erected.json")
    assert out["section_forces"].shape == (4, 2, 6)
    bad = copy.deepcopy(data)
    bad["section_forces"] = bad["section_forces"][:-1]
    with pytest.raises(InputError, match=r"erected.json: field 'section_forces' must be \(4, 2, 6\) numbers"):
        _schema.check(bad, _schema.ERECTED_SHAPE, "erected.json")
    bad = copy.deepcopy(data)
    bad["section_force"] = bad.pop("section_forces")
    with pytest.raises(InputError, match="unknown key 'section_force'"):
        _schema.check(bad, _schema.ERECTED_SHAPE, "erected.json")
    del data["section_forces"]
    _schema.check(data, _schema.ERECTED_SHAPE, "erected.json")
