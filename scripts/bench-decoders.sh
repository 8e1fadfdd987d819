#!/usr/bin/env bash
# Decode throughput of evshutter and faery 0.7.1 side by side on the same files.
# Usage: scripts/bench-decoders.sh [REPEATS] [ROUNDS]   (needs ../shared/data; installs faery in a venv)
#
# The tools take turns: each of ROUNDS rounds (default 3) times evshutter (best of REPEATS runs
# per file, default 20) and then faery (best of 7) on every file, so a slow spell of the machine
# hits both alike; the summary gives each tool's best over the rounds and the ratio per round.
set -euo pipefail
cd "$(dirname "$0")/.."
repeats="${1:-20}"
rounds="${2:-3}"
data=../shared/data/events
files=("$data/evt3_evk4_imx636_hd_10p8s.raw" "$data/evt2_gen3_vga_96ms.raw")
ros="$data/ros_evt3_vga_triggers.evt3"
for f in "${files[@]}" "$ros"; do
    [ -e "$f" ] || { echo "missing $f (the shared data set)"; exit 1; }
done
venv="${FAERY_VENV:-target/faery-venv}"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check faery==0.7.1 numpy
fi
cargo build --release --quiet
bin=./target/release/evshutter
echo "== machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
echo "== evshutter on the synthetic streams (one core, best of $repeats)"
dense=target/dense_synthetic_evt3.raw
"$bin" bench-decode --repeats "$repeats" --save-dense "$dense"
ours=$(mktemp)
theirs=$(mktemp)
trap 'rm -f "$ours" "$theirs"' EXIT
for round in $(seq "$rounds"); do
    echo "== round $round of $rounds: evshutter (best of $repeats), then faery 0.7.1 (Python API, best of 7)"
    "$bin" bench-decode "${files[@]}" "$dense" --repeats "$repeats" --dense-events 0 --json \
        | sed "s/^{/{\"round\":$round,/" >>"$ours"
    "$bin" bench-decode "$ros" --geometry 640x480 --repeats "$repeats" --dense-events 0 --json \
        | sed "s/^{/{\"round\":$round,/" >>"$ours"
    "$venv/bin/python" scripts/faery_decode_bench.py "${files[@]}" "$ros" "$dense" \
        | sed "s/^{/{\"round\": $round, /" >>"$theirs"
done
python3 scripts/compare_decoders.py "$ours" "$theirs"
