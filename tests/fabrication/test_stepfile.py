"""Tests of gscad._stepfile's canonical entity order: the written text permuted and renumbered in one pass
gives the bytes OpenCascade writes for the reordered model."""

from __future__ import annotations

import pytest

from fabrication_helpers import make_cylinder_grid
from gscad import _stepfile
from gscad.fabrication import bracing, layered
from gscad.fabrication.step import export_step

HEADER = (b"ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('a ''#2'' ; name'),'2;1');\n"
          b"FILE_NAME('x\nENDSEC;\nDATA;\n','1970');\nENDSEC;\nDATA;\n")
END = b"ENDSEC;\nEND-ISO-10303-21;\n"


def test_permuted_text_by_hand():
    # a string with '#' and ';', an instance over two lines, a header string that looks like the end
    # of the header; written 1, 4, 2, 3: old #4 -> #2, #2 -> #3, #3 -> #4
    data = (b"#1 = A('x #3;',#2,(#3,#4));\n#2 = B('',#4);\n#3 = C('long',\n  #4,#2);\n#4 = D(#3);\n")
    want = (b"#1 = A('x #3;',#3,(#4,#2));\n#2 = D(#4);\n#3 = B('',#2);\n#4 = C('long',\n  #2,#3);\n")
    assert _stepfile.permute_data_section(HEADER + data + END, [0, 3, 1, 2]) == HEADER + want + END
    # the identity keeps the text
    assert _stepfile.permute_data_section(HEADER + data + END, [0, 1, 2, 3]) == HEADER + data + END


def test_permuted_text_refused_when_not_laid_out_as_expected():
    data = b"#1 = A(#2);\n#2 = B('',#1);\n"
    assert _stepfile.permute_data_section(HEADER + data + END, [1, 0]) is not None
    assert _stepfile.permute_data_section(HEADER + data + END, [1, 1]) is None  # not a permutation
    assert _stepfile.permute_data_section(HEADER + data + END, [0, 1, 2]) is None  # 3 entities, 2 instances
    assert _stepfile.permute_data_section(HEADER + data.replace(b"#2 =", b"#7 ="), [1, 0]) is None
    # a long string broken over lines with ';' before the break: the quick split would be fooled
    broken = b"#1 = A('ab;\ncd',#2);\n#2 = B('',#1);\n"
    assert _stepfile.permute_data_section(HEADER + broken + END, [1, 0]) is None
    assert _stepfile.permute_data_section(HEADER + data, [1, 0]) is None  # no end of the data section


def test_keeps_layout_only_when_no_number_changes_length():
    assert _stepfile.keeps_layout([0, 1, 3, 2])
    assert not _stepfile.keeps_layout(list(range(8)) + [9, 8])  # old #10 becomes #9
    assert _stepfile.keeps_layout(list(range(8)) + [8, 9])
    assert _stepfile.keeps_layout(list(range(10)) + [12, 11, 10])  # #11 .. #13 among themselves


@pytest.mark.parametrize("solids", [False, True])
def test_written_file_is_the_reordered_model(tmp_path, monkeypatch, solids):
    tg = make_cylinder_grid(ni_half=3, nj=3)
    lg, br = layered(tg, 0.068), bracing(tg, "a", layer_offset=0.068)
    orders = []
    canonical = _stepfile.canonical_order
    monkeypatch.setattr(_stepfile, "canonical_order", lambda *a: orders.append(canonical(*a)) or orders[-1])
    quick = export_step(lg, tmp_path / "quick.step", bracing=br, solids=solids).read_bytes()
    # the colour blocks came in another order: the permutation does something here
    assert orders[0] is not None and orders[0] != sorted(orders[0])
    monkeypatch.setattr(_stepfile, "keeps_layout", lambda order: False)  # ChangeOrder on the model
    model = export_step(lg, tmp_path / "model.step", bracing=br, solids=solids).read_bytes()
    assert quick == model
