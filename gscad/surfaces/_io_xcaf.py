"""STEP and IGES through an XCAF document (faces, their names, the file's length unit); BREP files.

The document is in metres: OCC's readers convert every representation from the unit the file
declares. :func:`read_xcaf` also returns those declared units, so that ``units=`` can replace them.
"""

from __future__ import annotations

from pathlib import Path

from OCP.BRep import BRep_Builder
from OCP.BRepTools import BRepTools
from OCP.IFSelect import IFSelect_ReturnStatus
from OCP.STEPCAFControl import STEPCAFControl_Reader
from OCP.TCollection import TCollection_ExtendedString
from OCP.TDataStd import TDataStd_Name
from OCP.TDF import TDF_Label
from OCP.TDocStd import TDocStd_Document
from OCP.TopAbs import TopAbs_FACE, TopAbs_FORWARD
from OCP.TopExp import TopExp_Explorer
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import TopoDS_Shape
from OCP.XCAFApp import XCAFApp_Application
from OCP.XCAFDoc import XCAFDoc_DocumentTool

from gscad import _occ
from gscad.errors import InputError

__all__ = ["new_doc", "read_xcaf", "read_brep", "not_readable"]


def not_readable(p: Path, kind: str) -> InputError:
    return InputError(f"'{p}' is not a readable {kind} file: check that it was exported as {kind} "
                      "(not renamed from another format) and is complete; export it again if needed")


def new_doc() -> TDocStd_Document:
    doc = TDocStd_Document(TCollection_ExtendedString("XmlOcaf"))
    XCAFApp_Application.GetApplication_s().NewDocument(TCollection_ExtendedString("MDTV-XCAF"), doc)
    XCAFDoc_DocumentTool.SetLengthUnit_s(doc, 1.0)  # the document is in metres: readers convert into it
    return doc


def _label_name(label: TDF_Label) -> str:
    # FindAttribute on a label without a name crashes OCP 8.0 on XCAF sub-shape labels: ask first
    if label.IsNull() or not label.IsAttribute(TDataStd_Name.GetID_s()):
        return ""
    attr = TDataStd_Name()
    if label.FindAttribute(TDataStd_Name.GetID_s(), attr):
        return attr.Get().ToExtString().strip()
    return ""


class _FaceNames:
    """Names of faces keyed by their TShape: every located instance of a face finds the same name.

    OCP hashes a shape by its TShape and location but compares Python wrappers by identity, so the
    lookup hashes the unlocated face and confirms with ``IsPartner``.
    """

    def __init__(self) -> None:
        self._buckets: dict[int, list[tuple[TopoDS_Shape, str]]] = {}

    @staticmethod
    def _hash(face: TopoDS_Shape) -> int:
        return hash(face.Located(TopLoc_Location()).Oriented(TopAbs_FORWARD))

    def set(self, face: TopoDS_Shape, name: str, overwrite: bool = True) -> None:
        bucket = self._buckets.setdefault(self._hash(face), [])
        for k, (f, _) in enumerate(bucket):
            if f.IsPartner(face):
                if overwrite:
                    bucket[k] = (f, name)
                return
        bucket.append((face, name))

    def get(self, face: TopoDS_Shape) -> str:
        for f, name in self._buckets.get(self._hash(face), ()):
            if f.IsPartner(face):
                return name
        return ""


def faces_of(shape: TopoDS_Shape) -> list[TopoDS_Shape]:
    out = []
    if shape is None or shape.IsNull():
        return out
    explorer = TopExp_Explorer(shape, TopAbs_FACE)
    while explorer.More():
        out.append(explorer.Current())
        explorer.Next()
    return out


def _xcaf_faces(doc: TDocStd_Document) -> list[tuple[TopoDS_Shape, str]]:
    """Every face of the document with the name of its product (or sub-shape label)."""
    tool = XCAFDoc_DocumentTool.ShapeTool_s(doc.Main())
    names = _FaceNames()

    def visit(label: TDF_Label, inherited: str, depth: int = 0) -> None:
        name = _label_name(label) or inherited
        if depth > 64:  # a cyclic or absurdly deep assembly: its faces are still listed, unnamed
            return
        if tool.IsAssembly_s(label):
            comps = _occ.label_sequence()
            tool.GetComponents_s(label, comps)
            for i in range(1, comps.Length() + 1):
                visit(comps.Value(i), name, depth + 1)
        elif tool.IsReference_s(label):
            ref = TDF_Label()
            if tool.GetReferredShape_s(label, ref):
                visit(ref, _label_name(label) or name, depth + 1)
        else:
            for f in faces_of(tool.GetShape_s(label)):
                names.set(f, name, overwrite=False)
            subs = _occ.label_sequence()
            tool.GetSubShapes_s(label, subs)
            for i in range(1, subs.Length() + 1):
                sub_name = _label_name(subs.Value(i))
                if sub_name:
                    for f in faces_of(tool.GetShape_s(subs.Value(i))):
                        names.set(f, sub_name)

    free = _occ.label_sequence()
    tool.GetFreeShapes(free)
    out = []
    for i in range(1, free.Length() + 1):
        label = free.Value(i)
        visit(label, "")
        for f in faces_of(tool.GetShape_s(label)):  # located faces, in file order
            out.append((f, names.get(f)))
    return out


def _step_length_units(reader: STEPCAFControl_Reader) -> list[float]:
    """Metres per length unit of every unit context of a STEP file (distinct, file order)."""
    from OCP.STEPConstruct import STEPConstruct_UnitContext
    from OCP.StepGeom import (StepGeom_GeometricRepresentationContextAndGlobalUnitAssignedContext,
                              StepGeom_GeomRepContextAndGlobUnitAssCtxAndGlobUncertaintyAssCtx)
    from OCP.StepRepr import StepRepr_GlobalUnitAssignedContext

    combined = (StepGeom_GeometricRepresentationContextAndGlobalUnitAssignedContext,
                StepGeom_GeomRepContextAndGlobUnitAssCtxAndGlobUncertaintyAssCtx)
    model = reader.Reader().StepModel()
    out: list[float] = []
    for i in range(1, model.NbEntities() + 1):
        entity = model.Value(i)
        if isinstance(entity, combined):
            context = entity.GlobalUnitAssignedContext()
        elif isinstance(entity, StepRepr_GlobalUnitAssignedContext):
            context = entity
        else:
            continue
        unit = STEPConstruct_UnitContext()
        if context is not None and unit.ComputeFactors(context) == 0:
            scale = round(unit.LengthFactor() * 1e-3, 15)  # LengthFactor: mm per unit
            if scale > 0 and scale not in out:
                out.append(scale)
    return out


def _iges_length_units(reader) -> list[float]:
    """Metres per unit of an IGES file's global section (its one declared unit)."""
    section = reader.IGESModel().GlobalSection()
    scale = section.UnitValue() * 1e-3  # UnitValue: mm per unit
    return [round(scale, 15)] if scale > 0 else []


def read_xcaf(p: Path, kind: str) -> tuple[list[tuple[TopoDS_Shape, str]], list[float]]:
    """(faces in metres with their names, metres per unit of each length unit the file declares)."""
    if kind == "STEP":
        reader = STEPCAFControl_Reader()
    else:
        from OCP.IGESCAFControl import IGESCAFControl_Reader

        reader = IGESCAFControl_Reader()
    reader.SetNameMode(True)
    doc = new_doc()
    try:
        with _occ.quiet():
            status = reader.ReadFile(str(p))
            if status != IFSelect_ReturnStatus.IFSelect_RetDone:
                raise not_readable(p, kind)
            declared = _step_length_units(reader) if kind == "STEP" else _iges_length_units(reader)
            if not reader.Transfer(doc):
                raise not_readable(p, kind)
            faces = _xcaf_faces(doc)
    except InputError:
        raise
    except Exception as exc:  # Standard_Failure while parsing or transferring
        raise not_readable(p, kind) from exc
    return faces, declared


def read_brep(p: Path) -> list[tuple[TopoDS_Shape, str]]:
    shape = TopoDS_Shape()
    try:
        with _occ.quiet():
            ok = BRepTools.Read_s(shape, str(p), BRep_Builder())
    except Exception as exc:
        raise not_readable(p, "BREP") from exc
    if not ok or shape.IsNull():
        raise not_readable(p, "BREP")
    return [(f, "") for f in faces_of(shape)]
