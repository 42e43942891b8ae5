#!/usr/bin/python3
"""Check a ParaView .pvd series with the real VTK readers.

Usage: /usr/bin/python3 tests/check_vtk.py FILE.pvd

Needs the python `vtk` module (Debian: python3-vtk9, which installs it for /usr/bin/python3;
a pyenv `python3` on PATH usually lacks it).

Every DataSet entry of the .pvd is opened with vtkXMLUnstructuredGridReader (.vtu) or
vtkXMLPolyDataReader (.vtp) (vtkXMLGenericDataObjectReader for other XML types). Debian's
python3-vtk9 has no vtkPVDReader (it is ParaView's), so the .pvd is parsed as XML. When
vtkPVDReader is importable (ParaView's python, e.g. `pvbatch tests/check_vtk.py FILE.pvd`), the
.pvd is also loaded through it, as ParaView does: its time steps must be the listed times and
each time's blocks (name, points, cells) the files of that time in part order. Independently of VTK, the length of every inline
DataArray (binary or ascii) is compared with NumberOfPoints/cells × NumberOfComponents, since
VTK silently ignores surplus values.

Prints one JSON object on stdout:
  {"pvd": ..., "reader": ..., "times": [...], "ok": bool, "errors": [...],
   "pvd_reader": {"times", "blocks"} (only with vtkPVDReader),
   "datasets": [{"time", "part", "name", "file", "type", "points", "cells", "point_type",
                 "point_arrays": [{"name", "components", "type"}], "cell_arrays": [...]}]}
Exit status: 0 all files read and consistent; 1 a file failed to read or has an array of the
wrong length (messages on stderr too); 2 usage error, no vtk module, or the .pvd itself is
unreadable.
"""

import base64
import json
import math
import os
import struct
import sys
import xml.etree.ElementTree as ET


def die(message):
    print(f"check_vtk: {message}", file=sys.stderr)
    sys.exit(2)


try:
    import vtk  # noqa: E402
except ImportError:
    die(
        "the python 'vtk' module is not available to "
        f"{sys.executable}: install python3-vtk9 and run with /usr/bin/python3"
    )


def find_pvd_reader():
    """vtkPVDReader lives in ParaView, not in VTK proper."""
    if hasattr(vtk, "vtkPVDReader"):
        return vtk.vtkPVDReader
    try:
        from paraview.modules.vtkPVVTKExtensionsIOCore import vtkPVDReader

        return vtkPVDReader
    except Exception:  # noqa: BLE001 - any failure means "not available"
        return None


class Messages:
    """Captures what VTK reports (errors and warnings of readers, parsers, executives) instead
    of letting it print: observers on the objects we create, plus a string output window for
    messages of internal objects (the XML parser). The output window is only replaced when it
    is VTK's plain default: under ParaView (pvbatch) it also carries Python's stdout."""

    def __init__(self):
        self.observed = []
        self.window = None
        self.seen = 0  # the string window only grows: characters already taken
        if vtk.vtkOutputWindow.GetInstance().GetClassName() == "vtkOutputWindow":
            self.window = vtk.vtkStringOutputWindow()
            vtk.vtkOutputWindow.SetInstance(self.window)
            if hasattr(vtk, "vtkLogger"):
                # VTK 9 also logs every message to stderr by itself.
                vtk.vtkLogger.SetStderrVerbosity(vtk.vtkLogger.VERBOSITY_OFF)

    def watch(self, obj):
        def handler(caller, event, calldata):
            self.observed.append(str(calldata))

        handler.CallDataType = vtk.VTK_STRING
        obj.AddObserver("ErrorEvent", handler)
        obj.AddObserver("WarningEvent", handler)

    def take(self):
        """The messages since the last call, each as 'vtkClass: text'."""
        text = "\n".join(self.observed)
        self.observed = []
        if self.window is not None:
            full = self.window.GetOutput() or ""
            text, self.seen = text + "\n" + full[self.seen:], len(full)
        messages, block = [], []
        for line in text.splitlines() + ["ERROR: end"]:
            if line.startswith(("ERROR: In ", "Warning: In ")) or line == "ERROR: end":
                if block:
                    messages.append(clean(block))
                block = []
            elif line.strip():
                block.append(line.strip())
        return messages


def clean(lines):
    """['vtkFoo (0x..): message', 'details'...] -> 'vtkFoo: message'."""
    head, sep, rest = lines[0].partition("): ")
    if sep and " (0x" in head:
        return head.split(" (0x")[0] + ": " + rest
    return lines[0]


MESSAGES = Messages()


READERS = {
    ".vtu": "vtkXMLUnstructuredGridReader",
    ".vtp": "vtkXMLPolyDataReader",
    ".vti": "vtkXMLImageDataReader",
    ".vts": "vtkXMLStructuredGridReader",
    ".vtr": "vtkXMLRectilinearGridReader",
}

SCALAR_SIZES = {
    "Int8": 1, "UInt8": 1, "Int16": 2, "UInt16": 2, "Int32": 4, "UInt32": 4,
    "Int64": 8, "UInt64": 8, "Float32": 4, "Float64": 8,
}


def arrays(attribute_data):
    out = []
    for i in range(attribute_data.GetNumberOfArrays()):
        a = attribute_data.GetAbstractArray(i)
        out.append(
            {
                "name": a.GetName(),
                "components": a.GetNumberOfComponents(),
                "type": a.GetDataTypeAsString(),
                "tuples": a.GetNumberOfTuples(),
            }
        )
    return out


def read_with_vtk(path, errors):
    """Reads one file with VTK's XML reader; returns its summary (None if unreadable)."""
    ext = os.path.splitext(path)[1].lower()
    reader = getattr(vtk, READERS.get(ext, "vtkXMLGenericDataObjectReader"))()
    MESSAGES.watch(reader)
    MESSAGES.watch(reader.GetExecutive())
    MESSAGES.take()
    reader.SetFileName(path)
    ok = reader.GetExecutive().Update()
    messages = MESSAGES.take()
    if not ok or messages:
        detail = "; ".join(messages) or "the reader returned failure"
        errors.append(f"{path}: VTK could not read it: {detail}")
        return None
    data = reader.GetOutputDataObject(0)
    if data is None or not hasattr(data, "GetNumberOfPoints"):
        errors.append(f"{path}: VTK returned no data set")
        return None
    summary = {
        "type": data.GetClassName(),
        "points": data.GetNumberOfPoints(),
        "cells": data.GetNumberOfCells(),
        "point_type": (
            data.GetPoints().GetData().GetDataTypeAsString()
            if data.GetPoints() is not None
            else None
        ),
        "point_arrays": arrays(data.GetPointData()),
        "cell_arrays": arrays(data.GetCellData()),
    }
    if data.IsA("vtkPolyData"):
        summary["verts"] = data.GetNumberOfVerts()
        summary["lines"] = data.GetNumberOfLines()
        summary["polys"] = data.GetNumberOfPolys()
        summary["strips"] = data.GetNumberOfStrips()
    for where, count in (("point", summary["points"]), ("cell", summary["cells"])):
        for a in summary[f"{where}_arrays"]:
            if a["tuples"] != count:
                errors.append(
                    f"{path}: {where} array '{a['name']}' has {a['tuples']} tuples "
                    f"but the data set has {count} {where}s"
                )
    for where in ("point_arrays", "cell_arrays"):
        for a in summary[where]:
            del a["tuples"]
    return summary


def inline_length(array, header_type, compressed):
    """Number of scalar values stored in an inline DataArray, or None if not checkable."""
    fmt = array.get("format", "ascii")
    text = (array.text or "").strip()
    if fmt == "ascii":
        return len(text.split())
    if fmt != "binary" or compressed:
        return None  # appended or compressed data: left to VTK
    size = SCALAR_SIZES.get(array.get("type", ""))
    if size is None:
        return None
    head_size = 8 if header_type == "UInt64" else 4
    # The base64 header block is encoded separately only for compressed data, so the first
    # bytes of the decoded payload are the byte count.
    raw = base64.b64decode(text) if text else b""
    if len(raw) < head_size:
        raise ValueError(f"binary DataArray '{array.get('Name', '')}' has no length header")
    nbytes = struct.unpack("<Q" if head_size == 8 else "<I", raw[:head_size])[0]
    if len(raw) - head_size != nbytes:
        raise ValueError(
            f"binary DataArray '{array.get('Name', '')}' header says {nbytes} bytes "
            f"but carries {len(raw) - head_size}"
        )
    if nbytes % size:
        raise ValueError(f"binary DataArray '{array.get('Name', '')}' is not whole values")
    return nbytes // size


def check_lengths(path, errors):
    """Compares every inline array's length with the counts the piece declares."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as e:
        errors.append(f"{path}: not well-formed XML: {e}")
        return
    if root.get("byte_order", "LittleEndian") != "LittleEndian":
        return  # big-endian headers: left to VTK
    header_type = root.get("header_type", "UInt32")
    compressed = root.get("compressor") is not None
    for piece in root.iter("Piece"):
        npts = int(piece.get("NumberOfPoints", "0"))
        if root.get("type") == "PolyData":
            keys = ("NumberOfVerts", "NumberOfLines", "NumberOfStrips", "NumberOfPolys")
            ncells = sum(int(piece.get(k, "0")) for k in keys)
        else:
            ncells = int(piece.get("NumberOfCells", "0"))
        expected = []
        for section, count in (("PointData", npts), ("CellData", ncells)):
            for el in piece.findall(section):
                expected += [(a, count, section) for a in el.findall("DataArray")]
        for el in piece.findall("Points"):
            expected += [(a, npts, "Points") for a in el.findall("DataArray")]
        for array, count, section in expected:
            try:
                n = inline_length(array, header_type, compressed)
            except ValueError as e:
                errors.append(f"{path}: {section}: {e}")
                continue
            if n is None:
                continue
            comps = int(array.get("NumberOfComponents", "1"))
            if n != count * comps:
                errors.append(
                    f"{path}: {section} array '{array.get('Name', '(points)')}' holds {n} "
                    f"values, expected {count} x {comps} components"
                )


def parse_pvd(pvd):
    try:
        root = ET.parse(pvd).getroot()
    except (ET.ParseError, OSError) as e:
        die(f"cannot parse {pvd}: {e}")
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        die(f"{pvd}: not a VTK Collection file (root <{root.tag} type={root.get('type')!r}>)")
    collection = root.find("Collection")
    if collection is None:
        die(f"{pvd}: no <Collection> element")
    entries = []
    for i, ds in enumerate(collection.findall("DataSet")):
        file = ds.get("file")
        if not file:
            die(f"{pvd}: DataSet #{i} has no file attribute")
        try:
            time = float(ds.get("timestep", "0"))
            part = int(ds.get("part", "0"))
        except ValueError:
            die(
                f"{pvd}: DataSet #{i} ({file}) has timestep={ds.get('timestep')!r} "
                f"part={ds.get('part')!r}"
            )
        if not math.isfinite(time):
            die(f"{pvd}: DataSet #{i} ({file}) has a non-finite timestep")
        entries.append(
            {
                "time": time,
                "part": part,
                "name": ds.get("name"),
                "file": file,
            }
        )
    return entries


def leaves(data, name=None):
    """(block name, data set) for every leaf of a composite data set."""
    if data is None:
        return []
    if data.IsA("vtkMultiBlockDataSet"):
        from vtkmodules.vtkCommonDataModel import vtkCompositeDataSet

        out = []
        for i in range(data.GetNumberOfBlocks()):
            meta = data.GetMetaData(i) if data.HasMetaData(i) else None
            key = vtkCompositeDataSet.NAME()
            child = meta.Get(key) if meta is not None and meta.Has(key) else None
            out += leaves(data.GetBlock(i), name if name is not None else child)
        return out
    if data.IsA("vtkMultiPieceDataSet"):
        out = []
        for i in range(data.GetNumberOfPieces()):
            out += leaves(data.GetPiece(i), name)
        return out
    return [(name, data)]


def check_with_pvd_reader(reader_class, pvd, datasets, times, errors):
    """Loads the .pvd through ParaView's vtkPVDReader (what ParaView itself does): its time
    steps must be the listed times, and each time's blocks (name, points, cells) the files
    listed for that time in part order. Returns {"times": [...], "blocks": {time: [...]}}."""
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline

    reader = reader_class()
    MESSAGES.watch(reader)
    MESSAGES.watch(reader.GetExecutive())
    MESSAGES.take()
    reader.SetFileName(pvd)
    reader.UpdateInformation()
    info = reader.GetOutputInformation(0)
    key = vtkStreamingDemandDrivenPipeline.TIME_STEPS()
    steps = [float(t) for t in info.Get(key)] if info.Has(key) else []
    if steps != times:
        errors.append(f"{pvd}: vtkPVDReader sees times {steps}, the XML lists {times}")
    blocks = {}
    for t in steps:
        reader.UpdateTimeStep(t)
        got = [
            {"name": name, "points": d.GetNumberOfPoints(), "cells": d.GetNumberOfCells()}
            for name, d in leaves(reader.GetOutputDataObject(0))
        ]
        want = [
            {"name": d["name"], "points": d["points"], "cells": d["cells"]}
            for d in sorted((d for d in datasets if d["time"] == t), key=lambda d: d["part"])
        ]
        if got != want:
            errors.append(f"{pvd}: at time {t} vtkPVDReader gives blocks {got}, expected {want}")
        blocks[repr(t)] = got
    messages = MESSAGES.take()
    if messages:
        errors.append(f"{pvd}: vtkPVDReader: " + "; ".join(messages))
    return {"times": steps, "blocks": blocks}


def main(argv):
    if len(argv) != 2 or argv[1] in ("-h", "--help"):
        die("usage: /usr/bin/python3 tests/check_vtk.py FILE.pvd")
    pvd = argv[1]
    if not os.path.isfile(pvd):
        die(f"{pvd}: no such file")
    entries = parse_pvd(pvd)
    base = os.path.dirname(os.path.abspath(pvd))
    errors = []
    datasets = []
    for e in entries:
        path = os.path.join(base, e["file"])
        if not os.path.isfile(path):
            errors.append(f"{path}: listed in {pvd} but missing")
            continue
        summary = read_with_vtk(path, errors)
        check_lengths(path, errors)
        if summary is not None:
            datasets.append({**e, **summary})
    times = sorted({e["time"] for e in entries})
    result = {"pvd": pvd, "reader": "xml parse + vtkXML*Reader per file"}
    pvd_reader = find_pvd_reader()
    if pvd_reader is not None and not errors:
        result["reader"] = "vtkPVDReader + vtkXML*Reader per file"
        result["pvd_reader"] = check_with_pvd_reader(pvd_reader, pvd, datasets, times, errors)
    result.update(
        {"times": times, "ok": not errors, "errors": errors, "datasets": datasets}
    )
    print(json.dumps(result, indent=1))
    for msg in errors:
        print(f"check_vtk: {msg}", file=sys.stderr)
    return 0 if not errors else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
