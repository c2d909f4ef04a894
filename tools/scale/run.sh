#!/bin/sh
# The 1 M-read store run of the README ("A store at scale"): simulate the
# input once, then time `localize` end to end with /usr/bin/time -v.
#
#   tools/scale/run.sh [OUT_DIR] [METHODS]     (default /tmp/scale-store1m, "centroid pf auto")
#
# Needs a release build: cargo build --release -p tagtwin-cli
set -eu
here=$(cd "$(dirname "$0")" && pwd)
bin=${TAGTWIN:-$here/../../target/release/tagtwin}
out=${1:-/tmp/scale-store1m}
methods=${2:-centroid pf auto}
if [ ! -f "$out/reads.csv" ]; then
    "$bin" simulate store --seed 1 --config "$here/store-1m.toml" --out "$out"
fi
[ -f "$out/reads.csv.gz" ] || gzip -k "$out/reads.csv"
for m in $methods; do
    echo "== localize --method $m"
    /usr/bin/time -v "$bin" localize --reads "$out/reads.csv.gz" \
        --trajectory "$out/trajectory.tum" --device "$out/device.toml" \
        --method "$m" --out "$out/tags_$m.csv" 2> "$out/time_$m.txt"
    grep -E "Elapsed|Maximum resident|User time|System time" "$out/time_$m.txt"
done
