#!/usr/bin/env python3
"""A plain numpy implementation of `phalanx model build`'s geometry, for the speed
comparison in apps/phalanx/benches/model_build_vs_numpy.rs.

Written as a numpy user would write it, vectorised, reading with pandas' usual CSV
reader: stylus pivot calibration (least squares, METHODS section 3), mean receiver
poses at the reference posture, landmarks in their receivers' frames, the sagittal
plane through the landmarks and the vertical (section 7), and per joint a SCoRE centre
and SARA axis over the grasp (sections 4-5), the centres where the axes cross the plane,
and the bone lengths. It does less than our build (no cycle extraction, no per-cycle
solves, no soft-tissue drift model, no MP axis at the reference posture), which only
favours numpy.

usage: numpy_model_build.py SESSION OUT.json
"""

import json
import sys

import numpy as np
import pandas as pd


def rotations(df):
    """R = Rz(az) Ry(el) Rx(roll), one 3x3 per row."""
    az, el, ro = (np.radians(df[c].to_numpy()) for c in ("azimuth_deg", "elevation_deg", "roll_deg"))
    ca, sa, ce, se, cr, sr = np.cos(az), np.sin(az), np.cos(el), np.sin(el), np.cos(ro), np.sin(ro)
    r = np.empty((len(df), 3, 3))
    r[:, 0, 0] = ca * ce
    r[:, 0, 1] = ca * se * sr - sa * cr
    r[:, 0, 2] = ca * se * cr + sa * sr
    r[:, 1, 0] = sa * ce
    r[:, 1, 1] = sa * se * sr + ca * cr
    r[:, 1, 2] = sa * se * cr - ca * sr
    r[:, 2, 0] = -se
    r[:, 2, 1] = ce * sr
    r[:, 2, 2] = ce * cr
    return r


def positions(df):
    return df[["x_mm", "y_mm", "z_mm"]].to_numpy()


def station(df, s):
    return df[df["station"] == s]


def mean_rotation(r):
    u, _, vt = np.linalg.svd(r.sum(axis=0))
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    return u @ d @ vt


def paired(df, a, b):
    """Rows of stations a and b that share a frame."""
    pa, pb = station(df, a), station(df, b)
    m = pa.merge(pb, on="frame", suffixes=("_a", "_b"))
    ren = lambda suffix: m[[c for c in m.columns if c.endswith(suffix)]].rename(
        columns=lambda c: c[: -len(suffix)]
    )
    return ren("_a"), ren("_b")


def score_sara(ra, ta, rb, tb):
    """SCoRE: [R_a  -R_b] [c_a; c_b] = t_b - t_a over every frame; SARA: the weakest
    right singular vector. Returns the minimum-norm centre (hinge) and the axis."""
    n = len(ra)
    a = np.concatenate([ra, -rb], axis=2).reshape(3 * n, 6)
    b = (tb - ta).reshape(3 * n)
    u, s, vt = np.linalg.svd(a, full_matrices=False)
    x = vt[:5].T @ ((u[:, :5].T @ b) / s[:5])
    axis = vt[5, :3] / np.linalg.norm(vt[5, :3])
    return x[:3], axis


def main(session, out):
    meta = json.load(open(f"{session}/session.json"))
    if "digits" in meta:
        # A hand folder (docs/FORMATS.md): every pass built the same way, the thumb's in
        # the finger's slots (its metacarpal receiver as proximal, its proximal as
        # middle; landmarks cmc, mp, ip as mp, pip, dip). No two-axis CMC here: the
        # thumb's first joint is SCoRE + SARA like a finger's MP.
        digits = {}
        for digit in meta["digits"]:
            pass_dir = f"{session}/{digit}"
            st = json.load(open(f"{pass_dir}/session.json"))["stations"]
            if digit == "thumb":
                st = {"dorsum": st["dorsum"], "proximal": st["metacarpal"], "middle": st["proximal"],
                      "distal": st["distal"], "stylus": st["stylus"]}
                labels = {"mp": "cmc", "pip": "mp", "dip": "ip", "tip": "tip"}
            else:
                labels = {"mp": "mp", "pip": "pip", "dip": "dip", "tip": "tip"}
            digits[digit] = build(pass_dir, st, labels)
        model = {"format": "numpy-model-build", "digits": digits}
    else:
        model = build(session, meta["stations"], {"mp": "mp", "pip": "pip", "dip": "dip", "tip": "tip"})
    with open(out, "w") as f:
        json.dump(model, f, indent=2)


def build(session, st, labels):
    """One digit's build from a session folder; `labels` maps each slot to its landmark's label."""
    pivot = pd.read_csv(f"{session}/stylus_pivot.csv")
    reference = pd.read_csv(f"{session}/reference.csv")
    landmarks = pd.read_csv(f"{session}/landmarks.csv")
    grasp = pd.read_csv(f"{session}/grasp.csv")

    # Stylus pivot: [R_i  -I] [q; p] = -t_i.
    sp = station(pivot, st["stylus"])
    r, t = rotations(sp), positions(sp)
    n = len(sp)
    a = np.concatenate([r, -np.broadcast_to(np.eye(3), (n, 3, 3))], axis=2).reshape(3 * n, 6)
    qp, *_ = np.linalg.lstsq(a, -t.reshape(3 * n), rcond=None)
    tip_q = qp[:3]
    pivot_rms = np.sqrt((((a @ qp + t.reshape(3 * n)).reshape(n, 3)) ** 2).sum(axis=1).mean())

    # Reference posture: mean pose per receiver.
    ref = {}
    for seg in ("dorsum", "proximal", "middle", "distal"):
        rs = station(reference, st[seg])
        ref[seg] = (mean_rotation(rotations(rs)), positions(rs).mean(axis=0))

    # Landmarks: the stylus tip in the carrier receiver's frame, frame by frame, averaged,
    # then into the reference posture.
    carrier = {"mp": "dorsum", "pip": "proximal", "dip": "middle", "tip": "distal"}
    world = {}
    for label, seg in carrier.items():
        rows = landmarks[landmarks["label"] == labels[label]]
        s_df, c_df = paired(rows, st["stylus"], st[seg])
        tips = positions(s_df) + np.einsum("nij,j->ni", rotations(s_df), tip_q)
        rc = rotations(c_df)
        local = np.einsum("nji,nj->ni", rc, tips - positions(c_df)).mean(axis=0)
        rr, tr = ref[seg]
        world[label] = tr + rr @ local

    # Sagittal plane: the line through the landmarks and the vertical.
    pts = np.array([world[k] for k in ("mp", "pip", "dip", "tip")])
    e = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - e)
    d = vt[0] if vt[0] @ (pts[0] - pts[3]) > 0 else -vt[0]
    normal = np.cross(d, [0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal)

    # Joints: SCoRE centre line and SARA axis; the centre where it crosses the plane.
    centres = {}
    axes = {}
    for joint, (pa, ch) in {"mp": ("dorsum", "proximal"), "pip": ("proximal", "middle"), "dip": ("middle", "distal")}.items():
        a_df, b_df = paired(grasp, st[pa], st[ch])
        c_p, axis_p = score_sara(rotations(a_df), positions(a_df), rotations(b_df), positions(b_df))
        rr, tr = ref[pa]
        p0, ax = tr + rr @ c_p, rr @ axis_p
        centres[joint] = p0 + ax * ((e - p0) @ normal / (ax @ normal))
        axes[joint] = ax
    lengths = {
        "proximal": float(np.linalg.norm(centres["mp"] - centres["pip"])),
        "middle": float(np.linalg.norm(centres["pip"] - centres["dip"])),
        "distal": float(np.linalg.norm(centres["dip"] - world["tip"])),
    }
    return {
        "format": "numpy-model-build",
        "reference": {k: list(map(float, v)) for k, v in {**centres, "tip": world["tip"]}.items()},
        "axes": {k: list(map(float, v)) for k, v in axes.items()},
        "lengths_mm": lengths,
        "quality": {"pivot_rms_mm": float(pivot_rms)},
    }


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
