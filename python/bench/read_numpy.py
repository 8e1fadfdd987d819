"""Reading 10 M events into numpy: evshutter's Python API vs the Rust decoder vs faery.

    python python/bench/read_numpy.py [--file F.raw] [--events N] [--repeats R] [--bin PATH]

Without --file, a dense synthetic EVT 3.0 stream of N events (default 10,000,000) is written
by `evshutter bench-decode --save-dense`. Each reader decodes the same file R times; the best
and median wall times are printed side by side, with each reader's time over the Rust
decoder's (`evshutter bench-decode FILE --chunk 0`: the whole stream into one buffer, in
memory, the buffer reused from run to run) and over the Rust reader doing what `read` does
(`--read-file`: open the file, read every event into fresh buffers). faery (0.7.1, PyPI) is timed when it is importable. Run it on an idle machine.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import evshutter

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def timed(fn, repeats):
    times, n = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        n = fn()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times), n


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--file")
    ap.add_argument("--events", type=int, default=10_000_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "evshutter"))
    a = ap.parse_args()
    if not os.path.exists(a.bin):
        sys.exit(f"--bin {a.bin}: no evshutter binary (cargo build --release)")
    tmp = tempfile.TemporaryDirectory()
    path = a.file
    if path is None:
        path = os.path.join(tmp.name, "dense.raw")
        subprocess.run(
            [a.bin, "bench-decode", "--dense-events", str(a.events), "--save-dense", path,
             "--repeats", "1", "--json"],
            check=True, stdout=subprocess.DEVNULL,
        )
    out = subprocess.run(
        [a.bin, "bench-decode", path, "--dense-events", "0", "--chunk", "0",
         "--repeats", str(a.repeats), "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    rust = json.loads(out.strip().splitlines()[0])
    rows = [("Rust decoder (bench-decode --chunk 0)", rust["best_ms"] / 1e3, rust["median_ms"] / 1e3, rust["events"])]
    out = subprocess.run(
        [a.bin, "bench-decode", path, "--dense-events", "0", "--read-file",
         "--repeats", str(a.repeats), "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    read_all = json.loads(out.strip().splitlines()[0])
    rows.append(("Rust EventReader::read_all (--read-file)", read_all["best_ms"] / 1e3,
                 read_all["median_ms"] / 1e3, read_all["events"]))

    def ours():
        ev = evshutter.read(path)
        return len(ev["t"])

    rows.append(("evshutter.read (numpy columns)",) + timed(ours, a.repeats))
    try:
        import faery

        def theirs():
            chunks = list(faery.events_stream_from_file(path))
            return len(np.concatenate(chunks)) if chunks else 0

        rows.append(("faery 0.7.1 events_stream_from_file",) + timed(theirs, a.repeats))
    except ImportError:
        print("faery is not installed: pip install faery==0.7.1", file=sys.stderr)
    base = rows[0][1]
    print(f"{path}: {rust['events']:,} events, {rust['bytes']:,} bytes, best of {a.repeats}")
    print(f"{'reader':40} {'best s':>8} {'median s':>9} {'Mev/s':>7} {'× Rust':>7} {'× read_all':>10}")
    for name, best, median, n in rows:
        if n != rust["events"]:
            sys.exit(f"{name} read {n} events, the Rust decoder {rust['events']}")
        print(f"{name:40} {best:8.3f} {median:9.3f} {n / best / 1e6:7.1f} {best / base:7.2f} "
              f"{best / rows[1][1]:10.2f}")


if __name__ == "__main__":
    main()
