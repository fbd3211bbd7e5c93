"""Open every VTK file of a rodflow export with ParaView's own readers and report what they see.

Usage: pvpython load_vtk.py DIR

For each .vtp (XMLPolyDataReader), .vti (XMLImageDataReader) and .pvd (PVDReader) file in DIR,
prints the number of points and cells (for PolyData also verts / lines / polys), the point- and
cell-array names with their component counts, the number of NaN values of each array, and for a
PVD the time steps. Output: one line `RODFLOW_JSON {...}` (keyed by file name), so that the
calling test can skip whatever else ParaView prints.
"""

import json
import math
import os
import sys

from paraview import servermanager
from paraview import simple


def arrays(attribute_data):
    out = {}
    for k in range(attribute_data.GetNumberOfArrays()):
        arr = attribute_data.GetArray(k)
        if arr is None:
            continue
        nan = 0
        for i in range(arr.GetNumberOfTuples()):
            for c in range(arr.GetNumberOfComponents()):
                v = arr.GetComponent(i, c)
                if isinstance(v, float) and math.isnan(v):
                    nan += 1
        out[arr.GetName()] = {
            "components": arr.GetNumberOfComponents(),
            "tuples": arr.GetNumberOfTuples(),
            "nan": nan,
        }
    return out


def describe(reader):
    reader.UpdatePipeline()
    data = servermanager.Fetch(reader)
    info = {
        "class": data.GetClassName(),
        "points": data.GetNumberOfPoints(),
        "cells": data.GetNumberOfCells(),
        "point_arrays": arrays(data.GetPointData()),
        "cell_arrays": arrays(data.GetCellData()),
    }
    if data.IsA("vtkPolyData"):
        info["verts"] = data.GetNumberOfVerts()
        info["lines"] = data.GetNumberOfLines()
        info["polys"] = data.GetNumberOfPolys()
    if data.IsA("vtkImageData"):
        info["dimensions"] = list(data.GetDimensions())
        info["origin"] = list(data.GetOrigin())
        info["spacing"] = list(data.GetSpacing())
    return info


def main():
    directory = sys.argv[1]
    report = {}
    for name in sorted(os.listdir(directory)):
        path = os.path.join(directory, name)
        if name.endswith(".vtp"):
            reader = simple.XMLPolyDataReader(FileName=[path])
        elif name.endswith(".vti"):
            reader = simple.XMLImageDataReader(FileName=[path])
        elif name.endswith(".pvd"):
            reader = simple.PVDReader(FileName=path)
        else:
            continue
        info = describe(reader)
        if name.endswith(".pvd"):
            info["timesteps"] = list(reader.TimestepValues)
        report[name] = info
        simple.Delete(reader)
    print("RODFLOW_JSON " + json.dumps(report))


if __name__ == "__main__":
    main()
