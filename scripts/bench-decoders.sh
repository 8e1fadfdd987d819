#!/usr/bin/env bash
# Decode throughput of evshutter and faery 0.7.1 side by side on the same files, in one run.
# Usage: scripts/bench-decoders.sh [REPEATS]     (needs ../shared/data; installs faery in a venv)
set -euo pipefail
cd "$(dirname "$0")/.."
repeats="${1:-20}"
data=../shared/data/events
files=("$data/evt3_evk4_imx636_hd_10p8s.raw" "$data/evt2_gen3_vga_96ms.raw")
for f in "${files[@]}"; do
    [ -e "$f" ] || { echo "missing $f (the shared data set)"; exit 1; }
done
venv="${FAERY_VENV:-target/faery-venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check faery==0.7.1 numpy
fi
cargo build --release --quiet
echo "== machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
echo "== evshutter (one core, best of $repeats)"
dense=target/dense_synthetic_evt3.raw
./target/release/evshutter bench-decode "${files[@]}" --repeats "$repeats" --save-dense "$dense"
./target/release/evshutter bench-decode "$data/ros_evt3_vga_triggers.evt3" --geometry 640x480 \
    --repeats "$repeats" --dense-events 1000 | sed -n 3p
echo "== faery 0.7.1 (Python API, best of 7)"
"$venv/bin/python" scripts/faery_decode_bench.py "${files[@]}" "$data/ros_evt3_vga_triggers.evt3" "$dense"
