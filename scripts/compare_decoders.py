#!/usr/bin/env python3
"""Side-by-side summary of `evshutter bench-decode --json` and `faery_decode_bench.py` output.

Usage: python3 scripts/compare_decoders.py OURS.jsonl THEIRS.jsonl

Both files hold one JSON object per file and round (a "round" key added by
scripts/bench-decoders.sh). For each file it prints each tool's best time over all rounds, the
event rate at that time, the ratio of the two bests, and the range of the per-round ratios.
Files are matched by path; the event counts must agree.
"""
import json
import sys
from collections import defaultdict


def load(path, name_key):
    runs = defaultdict(dict)
    with open(path) as f:
        for line in f:
            if line.strip():
                r = json.loads(line)
                runs[r[name_key]][r["round"]] = r
    return runs


def main():
    ours = load(sys.argv[1], "name")
    theirs = load(sys.argv[2], "file")
    print(f"{'file':<52} {'events':>10} {'evshutter':>20} {'faery 0.7.1':>20} {'ratio':>6} {'per round':>12}")
    for path, our_rounds in ours.items():
        their_rounds = theirs.get(path)
        if not their_rounds:
            print(f"{path:<52} (no faery run)")
            continue
        events = {r["events"] for r in our_rounds.values()} | {r["events"] for r in their_rounds.values()}
        if len(events) != 1:
            sys.exit(f"{path}: the tools decoded different event counts {sorted(events)}")
        (n,) = events
        ours_best = min(r["best_ms"] for r in our_rounds.values())
        theirs_best = min(r["best_ms"] for r in their_rounds.values())
        per_round = [
            their_rounds[k]["best_ms"] / our_rounds[k]["best_ms"]
            for k in sorted(our_rounds)
            if k in their_rounds
        ]
        print(
            f"{path:<52} {n:>10} "
            f"{ours_best:>7.2f} ms {n / ours_best / 1e3:>6.1f} Mev/s "
            f"{theirs_best:>7.2f} ms {n / theirs_best / 1e3:>6.1f} Mev/s "
            f"{theirs_best / ours_best:>5.1f}x "
            f"{min(per_round):>5.1f}-{max(per_round):.1f}x"
        )


if __name__ == "__main__":
    main()
