#!/usr/bin/env python3
"""Decode throughput of faery (the peer we compare against) on the same files as `evshutter bench-decode`.

Usage: python3 scripts/faery_decode_bench.py FILE [FILE ...]   (needs `pip install faery==0.7.1`)

For each file it decodes the whole file through faery's Python API (events_stream_from_file →
chunks of numpy structured arrays, the way a user reads a file), repeats it, and prints the best
and median time and the CD event rate in Mev/s as one JSON line per file.
"""
import json
import statistics
import sys
import time

import faery


def decode_once(path, dimensions):
    kwargs = {}
    if dimensions is not None:
        # A headerless EVT 3.0 stream: name the type, version and size explicitly.
        kwargs.update(dimensions_fallback=dimensions, file_type="evt", version_fallback="evt3")
    stream = faery.events_stream_from_file(path, **kwargs)
    count = 0
    for chunk in stream:
        count += len(chunk)
    return count


def main():
    for path in sys.argv[1:]:
        dimensions = (640, 480) if path.endswith(".evt3") else None
        times = []
        count = 0
        for _ in range(7):
            start = time.perf_counter()
            count = decode_once(path, dimensions)
            times.append(time.perf_counter() - start)
        best = min(times)
        print(json.dumps({
            "tool": f"faery {faery.__version__}",
            "file": path,
            "events": count,
            "best_ms": round(best * 1e3, 2),
            "median_ms": round(statistics.median(times) * 1e3, 2),
            "mev_per_s": round(count / best / 1e6, 1),
        }))


if __name__ == "__main__":
    main()
