#!/usr/bin/env python3
"""The OpenCV pipeline that issue 18 item 6 compares `tagtwin track --frames` with.

A lab tool, not part of CI. Reads a frames folder (frames.csv: time_s,file),
camera.toml and markers.csv as tagtwin does, and writes a TUM trajectory of
the device:

1. cv2.aruco.ArucoDetector (the camera.toml dictionary) with
   CORNER_REFINE_SUBPIX, on the image read as grayscale;
2. per marker in markers.csv, cv2.solvePnPGeneric with SOLVEPNP_IPPE_SQUARE
   (both planar solutions), the one with the lower reprojection error kept;
3. T_WD = T_WM T_CM^-1 T_DC^-1 and tagtwin's default quality filters
   (range 0.15-3 m, line-of-sight angle <= 60 deg, reprojection <= 4 px);
   Of IPPE's two solutions, when the second's error is within 2x of the
   first's, the one nearer the previous frame's estimate (within 1 s);
4. per frame the median of its accepted device positions (the orientation
   of the marker nearest that median);
5. a constant-velocity Kalman filter and RTS smoother in numpy (position:
   white-acceleration PSD 0.5 m^2/s^3, sigma 1 cm; quaternion components:
   PSD 1 rad^2/s^3, sigma 1 deg: tagtwin's [kalman] defaults), bridging
   stretches up to 1 s without estimates, written at every frame time
   between the first and last estimate of each stretch.

Usage: track_opencv.py FRAMES_DIR CAMERA_TOML MARKERS_CSV OUT_TUM
(OPENCV_THREADS=N sets cv2.setNumThreads; by default OpenCV's own choice.)
"""

import csv
import os
import sys
import tomllib

import cv2
import numpy as np


def quat_to_rot(q):
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def rot_to_quat(r):
    t = np.trace(r)
    if t > 0:
        s = 0.5 / np.sqrt(t + 1.0)
        w = 0.25 / s
        x = (r[2, 1] - r[1, 2]) * s
        y = (r[0, 2] - r[2, 0]) * s
        z = (r[1, 0] - r[0, 1]) * s
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        w = (r[2, 1] - r[1, 2]) / s
        x = 0.25 * s
        y = (r[0, 1] + r[1, 0]) / s
        z = (r[0, 2] + r[2, 0]) / s
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        w = (r[0, 2] - r[2, 0]) / s
        x = (r[0, 1] + r[1, 0]) / s
        y = 0.25 * s
        z = (r[1, 2] + r[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        w = (r[1, 0] - r[0, 1]) / s
        x = (r[0, 2] + r[2, 0]) / s
        y = (r[1, 2] + r[2, 1]) / s
        z = 0.25 * s
    q = np.array([x, y, z, w])
    return q / np.linalg.norm(q)


def iso(r, t):
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = t
    return m


def read_inputs(frames_dir, camera_toml, markers_csv):
    with open(camera_toml, "rb") as f:
        cam = tomllib.load(f)
    k = np.array([[cam["fx"], 0, cam["cx"]], [0, cam["fy"], cam["cy"]], [0, 0, 1.0]])
    dist = np.array(cam.get("distortion", [0.0] * 5), dtype=float)
    t_dc = iso(
        quat_to_rot(cam.get("rotation", [0, 0, 0, 1])),
        np.array(cam.get("translation", [0, 0, 0]), dtype=float),
    )
    markers = {}
    with open(markers_csv) as f:
        for row in csv.DictReader(f):
            q = [float(row[c]) for c in ("qx", "qy", "qz", "qw")]
            p = [float(row[c]) for c in ("x", "y", "z")]
            markers[int(row["id"])] = (iso(quat_to_rot(q), np.array(p)), float(row["size_m"]))
    frames = []
    with open(os.path.join(frames_dir, "frames.csv")) as f:
        for row in csv.DictReader(f):
            frames.append((float(row["time_s"]), row["file"]))
    return k, dist, t_dc, cam.get("dictionary", "DICT_4X4_50"), markers, frames


def device_estimates(frames_dir, k, dist, t_dc, dict_name, markers, frames):
    """Per frame: (time, position or None, quaternion or None)."""
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dict_name))
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(dictionary, params)
    t_cd = np.linalg.inv(t_dc)
    out = []
    detected = accepted = 0
    last = None
    for time_s, name in frames:
        img = cv2.imread(os.path.join(frames_dir, name), cv2.IMREAD_GRAYSCALE)
        if img is None:
            out.append((time_s, None, None))
            continue
        corners, ids, _ = detector.detectMarkers(img)
        positions, quats = [], []
        if ids is not None:
            detected += len(ids)
            for c, mid in zip(corners, ids.ravel()):
                if int(mid) not in markers:
                    continue
                t_wm, s = markers[int(mid)]
                h = s / 2.0
                obj = np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)
                img_pts = c.reshape(4, 2).astype(np.float64)
                n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
                    obj, img_pts, k, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE
                )
                if n == 0:
                    continue
                errs = np.asarray(errs).ravel()
                order = np.argsort(errs)
                # Both planar solutions as candidates when the second
                # explains the corners nearly as well (the ambiguity).
                cands = [int(order[0])]
                if len(order) > 1 and errs[order[1]] < 2.0 * max(errs[order[0]], 0.1):
                    cands.append(int(order[1]))
                options = []
                for j in cands:
                    err = float(errs[j])
                    r_cm, _ = cv2.Rodrigues(rvecs[j])
                    t_mc = np.linalg.inv(iso(r_cm, tvecs[j].ravel()))
                    cam_in_marker = t_mc[:3, 3]
                    rng = np.linalg.norm(cam_in_marker)
                    if not (0.15 <= rng <= 3.0) or err > 4.0:
                        continue
                    if cam_in_marker[2] / rng < np.cos(np.radians(60.0)):
                        continue
                    options.append(t_wm @ t_mc @ t_cd)
                if not options:
                    continue
                # Of the two, the one nearer the last frame's estimate
                # (within 1 s), else the lower reprojection error.
                t_wd = options[0]
                if last is not None and time_s - last[0] <= 1.0 and len(options) > 1:
                    t_wd = min(options, key=lambda m: np.linalg.norm(m[:3, 3] - last[1]))
                positions.append(t_wd[:3, 3])
                quats.append(rot_to_quat(t_wd[:3, :3]))
                accepted += 1
        if positions:
            # The marker nearest the frame's median position gives the
            # orientation; the position is the median (robust to a flip).
            med = np.median(positions, axis=0)
            best = int(np.argmin([np.linalg.norm(p - med) for p in positions]))
            out.append((time_s, med, quats[best]))
            last = (time_s, med)
        else:
            out.append((time_s, None, None))
    print(f"opencv: {detected} markers detected, {accepted} accepted", file=sys.stderr)
    return out


def kf_rts(times, zs, psd, var, init_rate_var):
    """Constant-velocity KF + RTS over columns of zs (rows may be NaN)."""
    n, d = zs.shape
    x = np.zeros((n, 2 * d))
    p = np.zeros((n, 2 * d, 2 * d))
    xp = np.zeros_like(x)
    pp = np.zeros_like(p)
    fs = np.zeros_like(p)
    h = np.hstack([np.eye(d), np.zeros((d, d))])
    r = var * np.eye(d)
    first = int(np.flatnonzero(~np.isnan(zs[:, 0]))[0])
    assert first == 0
    x[0, :d] = zs[0]
    p[0] = np.diag([var] * d + [init_rate_var] * d)
    xp[0], pp[0] = x[0], p[0]
    for i in range(1, n):
        dt = times[i] - times[i - 1]
        f = np.eye(2 * d)
        f[:d, d:] = dt * np.eye(d)
        q = np.block(
            [
                [psd * dt**3 / 3 * np.eye(d), psd * dt**2 / 2 * np.eye(d)],
                [psd * dt**2 / 2 * np.eye(d), psd * dt * np.eye(d)],
            ]
        )
        fs[i] = f
        xp[i] = f @ x[i - 1]
        pp[i] = f @ p[i - 1] @ f.T + q
        if np.isnan(zs[i, 0]):
            x[i], p[i] = xp[i], pp[i]
            continue
        s = h @ pp[i] @ h.T + r
        g = pp[i] @ h.T @ np.linalg.inv(s)
        x[i] = xp[i] + g @ (zs[i] - h @ xp[i])
        p[i] = (np.eye(2 * d) - g @ h) @ pp[i]
    xs = x.copy()
    for i in range(n - 2, -1, -1):
        c = p[i] @ fs[i + 1].T @ np.linalg.inv(pp[i + 1])
        xs[i] = x[i] + c @ (xs[i + 1] - xp[i + 1])
    return xs[:, :d]


def smooth(estimates, max_gap_s=1.0):
    """Stretches of frames whose estimates are at most max_gap_s apart,
    each smoothed from its first to its last estimate."""
    have = [i for i, e in enumerate(estimates) if e[1] is not None]
    stretches, start = [], None
    for a, b in zip(have, have[1:] + [None]):
        if start is None:
            start = a
        if b is None or estimates[b][0] - estimates[a][0] > max_gap_s:
            stretches.append((start, a))
            start = None
    rows = []
    for s, e in stretches:
        seg = estimates[s : e + 1]
        times = np.array([t for t, _, _ in seg])
        pos = np.array([p if p is not None else [np.nan] * 3 for _, p, _ in seg])
        ref = seg[0][2]
        quat = []
        for _, _, q in seg:
            if q is None:
                quat.append([np.nan] * 4)
            else:
                quat.append(q if np.dot(q, ref) >= 0 else -q)
                ref = quat[-1]
        quat = np.array(quat)
        ps = kf_rts(times, pos, 0.5, 0.01**2, 1.0)
        qs = kf_rts(times, quat, 1.0, np.radians(1.0) ** 2, np.radians(90.0) ** 2)
        for t, p, q in zip(times, ps, qs):
            rows.append((t, p, q / np.linalg.norm(q)))
    return rows


def main():
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    frames_dir, camera_toml, markers_csv, out = sys.argv[1:]
    if os.environ.get("OPENCV_THREADS"):
        cv2.setNumThreads(int(os.environ["OPENCV_THREADS"]))
    k, dist, t_dc, dict_name, markers, frames = read_inputs(frames_dir, camera_toml, markers_csv)
    est = device_estimates(frames_dir, k, dist, t_dc, dict_name, markers, frames)
    rows = smooth(est)
    with open(out, "w") as f:
        f.write("# timestamp tx ty tz qx qy qz qw (OpenCV ArUco + IPPE_SQUARE + KF/RTS)\n")
        for t, p, q in rows:
            f.write(f"{t:.6f} {p[0]:.6f} {p[1]:.6f} {p[2]:.6f} {q[0]:.6f} {q[1]:.6f} {q[2]:.6f} {q[3]:.6f}\n")
    print(f"opencv: {len(rows)} poses written to {out}", file=sys.stderr)


if __name__ == "__main__":
    main()
