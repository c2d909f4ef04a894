#!/usr/bin/env python3
"""Dump OpenCV's predefined ArUco dictionaries to crates/markers/data/dictionaries.rs.

Development-time only (needs opencv-python-headless); the build and the tests
never run it. Each marker's bits are read from cv2.aruco.generateImageMarker
at one pixel per cell with a one-cell border: bit (row r, column c) of the
inner n x n grid is bit `r * n + c` counted from the most significant end of
the n*n used bits, 1 = white. Smaller dictionaries of one family are checked to
be prefixes of the largest and share its table.

Usage: python3 tools/dictionaries/dump.py [OUT.rs]
       python3 tools/dictionaries/dump.py --fixtures crates/markers/tests/fixtures
       python3 tools/dictionaries/dump.py --scene crates/markers/tests/fixtures
"""
import sys

import cv2
import numpy as np

NAMES = [
    "DICT_4X4_50", "DICT_4X4_100", "DICT_4X4_250", "DICT_4X4_1000",
    "DICT_5X5_50", "DICT_5X5_100", "DICT_5X5_250", "DICT_5X5_1000",
    "DICT_6X6_50", "DICT_6X6_100", "DICT_6X6_250", "DICT_6X6_1000",
    "DICT_7X7_50", "DICT_7X7_100", "DICT_7X7_250", "DICT_7X7_1000",
    "DICT_ARUCO_ORIGINAL",
    "DICT_APRILTAG_16h5", "DICT_APRILTAG_25h9", "DICT_APRILTAG_36h10", "DICT_APRILTAG_36h11",
]


def codes(d):
    n = d.markerSize
    out = []
    for i in range(d.bytesList.shape[0]):
        img = cv2.aruco.generateImageMarker(d, i, n + 2, borderBits=1)
        inner = (img[1:-1, 1:-1] > 127).astype(np.uint64).ravel()
        v = 0
        for b in inner:
            v = (v << 1) | int(b)
        out.append(v)
    return out


FIXTURES = [
    # (dictionary, id, pixels per cell, border bits)
    ("DICT_4X4_50", 7, 3, 1),
    ("DICT_6X6_250", 23, 2, 2),
    ("DICT_APRILTAG_36h11", 5, 2, 1),
    ("DICT_ARUCO_ORIGINAL", 1000, 1, 1),
]


def fixtures(folder):
    """Tiny PNGs of generateImageMarker output for the render test."""
    for name, i, ppc, border in FIXTURES:
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
        side = (d.markerSize + 2 * border) * ppc
        img = cv2.aruco.generateImageMarker(d, i, side, borderBits=border)
        # RGB, the format tagtwin_io reads.
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
        cv2.imwrite("%s/%s_id%d_ppc%d_b%d.png" % (folder, name, i, ppc, border), img)


def scene(folder):
    """A small scene for the detector: two DICT_4X4_50 markers warped by
    cv2.warpPerspective onto a gradient, blurred; writes scene.png and
    scene_corners.csv with the true corners and cv2's detections."""
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    w, h = 320, 240
    xs, ys = np.meshgrid(np.arange(w), np.arange(h))
    img = (90 + 0.25 * xs + 0.15 * ys + 20 * np.sin(xs * 0.09) * np.cos(ys * 0.07)).astype(np.float64)
    rows = []
    placements = [
        (7, [[40, 50], [130, 40], [140, 125], [35, 135]]),
        (23, [[190, 110], [280, 95], [300, 200], [200, 215]]),
    ]
    for mid, quad in placements:
        ppc = 20
        side = 8 * ppc  # 4 bits + border, + 1 quiet cell each side
        m = np.full((side, side), 255, np.uint8)
        m[ppc:-ppc, ppc:-ppc] = cv2.aruco.generateImageMarker(d, mid, 6 * ppc, borderBits=1)
        src = np.float32([[-0.5, -0.5], [side - 0.5, -0.5], [side - 0.5, side - 0.5], [-0.5, side - 0.5]])
        H = cv2.getPerspectiveTransform(src, np.float32(quad))
        warped = cv2.warpPerspective(m.astype(np.float64), H, (w, h), flags=cv2.INTER_AREA)
        mask = cv2.warpPerspective(np.ones((side, side)), H, (w, h), flags=cv2.INTER_AREA)
        img = img * (1 - mask) + warped
        outer = np.float64([[ppc - 0.5, ppc - 0.5], [side - ppc - 0.5, ppc - 0.5],
                            [side - ppc - 0.5, side - ppc - 0.5], [ppc - 0.5, side - ppc - 0.5]])
        truth = cv2.perspectiveTransform(outer.reshape(-1, 1, 2), H).reshape(-1, 2)
        rows.append(("truth", mid, truth))
    img = cv2.GaussianBlur(img, (5, 5), 1.0)
    img = np.clip(np.round(img), 0, 255).astype(np.uint8)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    corners, ids, _ = cv2.aruco.ArucoDetector(d, params).detectMarkers(img)
    for c, i in zip(corners, ids.ravel()):
        rows.append(("opencv", int(i), c.reshape(-1, 2)))
    cv2.imwrite("%s/scene.png" % folder, cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    with open("%s/scene_corners.csv" % folder, "w") as f:
        f.write("# DICT_4X4_50 scene by tools/dictionaries/dump.py --scene, OpenCV %s\n" % cv2.__version__)
        f.write("source,id,x0,y0,x1,y1,x2,y2,x3,y3\n")
        for src_name, i, c in rows:
            f.write("%s,%d,%s\n" % (src_name, i, ",".join("%.4f" % v for v in c.ravel())))


def main():
    if len(sys.argv) > 2 and sys.argv[1] == "--fixtures":
        fixtures(sys.argv[2])
        return
    if len(sys.argv) > 2 and sys.argv[1] == "--scene":
        scene(sys.argv[2])
        return
    out = sys.argv[1] if len(sys.argv) > 1 else "crates/markers/data/dictionaries.rs"
    tables = {}  # table name -> list of codes
    entries = []
    for name in NAMES:
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
        c = codes(d)
        table = None
        for tname, tcodes in tables.items():
            if tname.startswith("T%d_" % d.markerSize) and tcodes[: len(c)] == c:
                table = tname
                break
            if tname.startswith("T%d_" % d.markerSize) and c[: len(tcodes)] == tcodes:
                tables[tname] = c
                table = tname
                break
        if table is None:
            base = name.replace("DICT_", "").upper()
            if base[1] == "X":
                base = "ARUCO_" + base[:3]
            table = "T%d_%s" % (d.markerSize, base)
            tables[table] = c
        entries.append((name, d.markerSize, d.maxCorrectionBits, len(c), table))
    lines = [
        "// @generated by tools/dictionaries/dump.py from OpenCV %s; do not edit." % cv2.__version__,
        "// Data tables of OpenCV's predefined ArUco dictionaries (Apache-2.0),",
        "// reproduced for interoperability. See crates/markers/data/README.md.",
        "",
        "/// (name, marker size in bits, max correction bits, number of markers, codes).",
        "pub(crate) static DICTIONARIES: &[(&str, usize, usize, usize, &[u64])] = &[",
    ]
    for name, n, corr, count, table in entries:
        lines.append('    ("%s", %d, %d, %d, &%s),' % (name, n, corr, count, table))
    lines.append("];")
    for tname, c in tables.items():
        lines.append("")
        lines.append("static %s: [u64; %d] = [" % (tname, len(c)))
        for k in range(0, len(c), 6):
            lines.append("    " + " ".join("0x%x," % v for v in c[k : k + 6]))
        lines.append("];")
    with open(out, "w") as f:
        f.write("\n".join(lines) + "\n")
    for e in entries:
        print(*e)


if __name__ == "__main__":
    main()
