#!/usr/bin/env bash
# Issue 18 item 6: `tagtwin track --frames` against an OpenCV pipeline
# (track_opencv.py: ArucoDetector + CORNER_REFINE_SUBPIX, solvePnP
# IPPE_SQUARE, the same quality filters, a constant-velocity KF + RTS
# smoother in numpy) on the same frames, PNG and JPEG, in the same run,
# each as a whole process. A lab tool, not part of CI: it installs
# opencv-python-headless and numpy into a venv under /tmp with pip.
#
# Usage: tools/opencv/compare.sh SCAN_DIR [RUNS]
#   SCAN_DIR: a `tagtwin simulate shelf-markers-hard --frames --out SCAN_DIR`
#   folder (camera.toml, markers.csv, frames/ with frames.csv and PNGs).
#   A JPEG copy of the frames (quality 95, cv2.imwrite) is made beside it,
#   in SCAN_DIR/frames_jpg, once.
# Environment: TAGTWIN (the binary; default target/release/tagtwin),
#   VENV (default /tmp/tagtwin-opencv-venv), THREADS (RAYON_NUM_THREADS for
#   tagtwin, and the OpenCV/numpy thread count; default 2).
# Prints per format and pipeline: wall, CPU (user+sys), peak RSS (medians
# of farm-bench's paired runs) and the smoothed trajectory's ATE against
# frames/trajectory_true.tum (`tagtwin traj-eval`, no alignment).
set -euo pipefail
scan=${1:?usage: compare.sh SCAN_DIR [RUNS]}
runs=${2:-3}
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
tagtwin=${TAGTWIN:-$root/target/release/tagtwin}
venv=${VENV:-/tmp/tagtwin-opencv-venv}
threads=${THREADS:-2}
[ -x "$tagtwin" ] || { echo "no $tagtwin: cargo build --release -p tagtwin-cli" >&2; exit 1; }

if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -c 'import cv2, numpy' 2>/dev/null ||
  "$venv/bin/pip" install -q opencv-python-headless numpy
py="$venv/bin/python"
echo "opencv $("$py" -c 'import cv2; print(cv2.__version__)'), numpy $("$py" -c 'import numpy; print(numpy.__version__)')"

# The JPEG copy of the frames (and a frames.csv naming the .jpg files).
jpg="$scan/frames_jpg"
if [ ! -f "$jpg/frames.csv" ]; then
  mkdir -p "$jpg"
  "$py" - "$scan/frames" "$jpg" <<'EOF'
import csv, os, sys, cv2
src, dst = sys.argv[1:]
rows = list(csv.DictReader(open(os.path.join(src, "frames.csv"))))
with open(os.path.join(dst, "frames.csv"), "w") as f:
    f.write("time_s,file\n")
    for r in rows:
        name = os.path.splitext(r["file"])[0] + ".jpg"
        img = cv2.imread(os.path.join(src, r["file"]), cv2.IMREAD_UNCHANGED)
        cv2.imwrite(os.path.join(dst, name), img, [cv2.IMWRITE_JPEG_QUALITY, 95])
        f.write(f"{r['time_s']},{name}\n")
EOF
  cp "$scan/frames/trajectory_true.tum" "$jpg/"
fi
n=$(($(wc -l < "$scan/frames/frames.csv") - 1))
echo "frames: $n, $(du -sh "$scan/frames" | cut -f1) PNG, $(du -sh "$jpg" | cut -f1) JPEG"
echo "load: $(uptime)"

out=$(mktemp -d /tmp/tagtwin-compare.XXXXXX)
export RAYON_NUM_THREADS=$threads OMP_NUM_THREADS=$threads OPENBLAS_NUM_THREADS=$threads
printf '\n| frames | pipeline | wall s | CPU s | peak RSS MB | ATE RMSE | ATE max | poses |\n|---|---|---|---|---|---|---|---|\n' > "$out/table.md"
for fmt in png jpg; do
  dir="$scan/frames"; [ $fmt = jpg ] && dir="$jpg"
  tt="$out/tagtwin_$fmt.tum"; ot="$out/opencv_$fmt.tum"
  a="$tagtwin track --frames $dir --camera $scan/camera.toml --markers $scan/markers.csv --out $tt"
  b="$py $here/track_opencv.py $dir $scan/camera.toml $scan/markers.csv $ot"
  echo "== $fmt: A = tagtwin, B = OpenCV"
  farm-bench -n "$runs" --warmup 1 --timeout 1800 --vs "$b" -- $a | tee "$out/bench_$fmt.txt"
  for who in tagtwin opencv; do
    traj="$out/${who}_$fmt.tum"
    "$tagtwin" traj-eval --truth "$scan/frames/trajectory_true.tum" --est "$traj" --json > "$out/${who}_$fmt.json"
    "$py" - "$out/bench_$fmt.txt" "$out/${who}_$fmt.json" "$who" "$fmt" >> "$out/table.md" <<'EOF'
import json, re, sys
bench, ev, who, fmt = sys.argv[1:]
text = open(bench).read()
side = "A" if who == "tagtwin" else "B"
def med(key):
    # farm-bench prints "<key> min median max" per command; take the median.
    for line in text.splitlines():
        l = line.strip()
        if l.startswith(side) and key in l:
            nums = re.findall(r"[-+]?\d+(?:\.\d+)?", l.split(key, 1)[1])
            if len(nums) >= 2:
                return nums[1]
    return "?"
e = json.load(open(ev))
ape = e["ape_translation_m"]
rmse, mx, n = ape["rmse"], ape["max"], ape["n"]
print(f"| {fmt.upper().replace('JPG', 'JPEG')} | {who} | {med('wall')} | {med('cpu')} | {med('peak')} | {100 * rmse:.2f} cm | {100 * mx:.1f} cm | {n} of {e['n_reference']} |")
EOF
  done
done
cat "$out/table.md"
echo "(outputs in $out)"
