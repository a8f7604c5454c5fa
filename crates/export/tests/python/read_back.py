"""Reads a file phalanx exported with the reader a lab would use, and prints what it
read as JSON on stdout (missing values as null), for tests/readers.rs to compare.

    read_back.py c3d FILE      ezc3d
    read_back.py trc FILE      OpenSim TimeSeriesTableVec3 (TRCFileAdapter)
    read_back.py mot FILE      OpenSim TimeSeriesTable
    read_back.py storage FILE  OpenSim Storage (the legacy reader)
"""

import json
import math
import sys


def opensim_quiet():
    """OpenSim, without its opensim.log in the working directory."""
    import opensim

    opensim.Logger.removeFileSink()
    return opensim


def number(v):
    v = float(v)
    return None if math.isnan(v) else v


def c3d(path):
    import ezc3d

    c = ezc3d.c3d(path)
    point = c["parameters"]["POINT"]
    data = c["data"]["points"]  # (4, points, frames), homogeneous
    residuals = c["data"]["meta_points"]["residuals"]  # (1, points, frames)
    frames = data.shape[2]
    return {
        "labels": list(point["LABELS"]["value"]),
        "units": point["UNITS"]["value"][0],
        "rate": float(point["RATE"]["value"][0]),
        "header_rate": float(c["header"]["points"]["frame_rate"]),
        "first_frame": int(c["header"]["points"]["first_frame"]),
        "last_frame": int(c["header"]["points"]["last_frame"]),
        "points": [
            [
                None
                if residuals[0, j, k] < 0
                else [number(data[i, j, k]) for i in range(3)]
                for j in range(data.shape[1])
            ]
            for k in range(frames)
        ],
        "residuals": [[float(residuals[0, j, k]) for j in range(data.shape[1])] for k in range(frames)],
    }


def trc(path):
    opensim = opensim_quiet()

    t = opensim.TimeSeriesTableVec3(path)
    rows = []
    for k in range(t.getNumRows()):
        row = t.getRowAtIndex(k)
        points = []
        for j in range(row.size()):
            v = row[j]
            xyz = [number(v.get(i)) for i in range(3)]
            points.append(None if any(x is None for x in xyz) else xyz)
        rows.append(points)
    return {
        "labels": list(t.getColumnLabels()),
        "rate": float(t.getTableMetaDataAsString("DataRate")),
        "units": t.getTableMetaDataAsString("Units"),
        "times": list(t.getIndependentColumn()),
        "points": rows,
    }


def mot(path):
    opensim = opensim_quiet()

    t = opensim.TimeSeriesTable(path)
    rows = []
    for k in range(t.getNumRows()):
        row = t.getRowAtIndex(k)
        rows.append([number(row[j]) for j in range(row.size())])
    return {
        "labels": list(t.getColumnLabels()),
        "in_degrees": t.getTableMetaDataAsString("inDegrees"),
        "times": list(t.getIndependentColumn()),
        "values": rows,
    }


def storage(path):
    opensim = opensim_quiet()

    # Storage reports what it read on stdout, where the JSON goes.
    opensim.Logger.setLevelString("off")
    s = opensim.Storage(path)
    labels = s.getColumnLabels()
    rows, times = [], []
    for k in range(s.getSize()):
        v = s.getStateVector(k)
        d = v.getData()
        times.append(v.getTime())
        rows.append([number(d.get(j)) for j in range(d.getSize())])
    return {
        "labels": [labels.get(i) for i in range(labels.getSize())],
        "in_degrees": bool(s.isInDegrees()),
        "times": times,
        "values": rows,
    }


if __name__ == "__main__":
    kind, path = sys.argv[1], sys.argv[2]
    out = {"c3d": c3d, "trc": trc, "mot": mot, "storage": storage}[kind](path)
    json.dump(out, sys.stdout)
