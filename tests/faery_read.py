"""Reads an event file with faery and prints what it decoded, for tests/interop_faery.rs.

Usage: python faery_read.py FILE [TRIGGER_DAT]

FILE is a Prophesee .raw (EVT 2.0 / 2.1 / 3.0, decoded with faery's own EVT decoder, which also
yields trigger events) or a .dat CD file; TRIGGER_DAT is the matching EventExtTrigger .dat.
A `% evshutter_time_base_us N` header line (our extension, docs/format.md) is added to every
time, since faery does not know it: that is exactly what our readers do.

Prints one JSON object: the geometry, the CD event count, the four SHA3-224 digests (t as u64
LE, x and y as u16 LE, on as one byte: faery's test-suite convention) and the triggers' count,
edges, Σt and edges per channel, shaped like `evshutter inspect --json`.
"""

import hashlib
import json
import sys

import numpy as np
from faery.extension import dat, evt


def time_base(path):
    """The evshutter_time_base_us header value of a `% key value` header, or 0."""
    base = 0
    with open(path, "rb") as f:
        while True:
            line = f.readline()
            if not line.startswith(b"% "):
                break
            parts = line[2:].decode("ascii", "replace").split()
            if len(parts) == 2 and parts[0] == "evshutter_time_base_us":
                base = int(parts[1])
            if parts == ["end"]:
                break
    return base


def digest(array):
    return hashlib.sha3_224(np.ascontiguousarray(array).tobytes()).hexdigest()


def main():
    path = sys.argv[1]
    events, triggers = [], []
    if path.endswith(".dat"):
        decoder = dat.Decoder(path, None, None)
        with decoder:
            dimensions = decoder.dimensions
            events = [chunk for chunk in decoder]
        if len(sys.argv) > 2:
            tdecoder = dat.Decoder(sys.argv[2], None, None)
            with tdecoder:
                triggers = [chunk for chunk in tdecoder]
            trigger_base = time_base(sys.argv[2])
        else:
            trigger_base = 0
    else:
        decoder = evt.Decoder(path, None, None)
        with decoder:
            dimensions = decoder.dimensions
            for packet in decoder:
                if "events" in packet:
                    events.append(packet["events"])
                if "triggers" in packet:
                    triggers.append(packet["triggers"])
        trigger_base = time_base(path)
    base = time_base(path)
    if events:
        a = np.concatenate(events)
    else:
        a = np.zeros(0, dtype=[("t", "<u8"), ("x", "<u2"), ("y", "<u2"), ("on", "?")])
    t = a["t"].astype("<u8") + np.uint64(base)
    # faery's .dat CD records carry the polarity as `payload`.
    on = a[next(n for n in ("on", "payload") if n in a.dtype.names)]
    result = {
        "width": int(dimensions[0]),
        "height": int(dimensions[1]),
        "events": int(len(a)),
        "on": int(np.count_nonzero(on)),
        "t_first_us": int(t[0]) if len(t) else None,
        "t_last_us": int(t[-1]) if len(t) else None,
        "digests": {
            "t": digest(t),
            "x": digest(a["x"].astype("<u2")),
            "y": digest(a["y"].astype("<u2")),
            "on": digest(on.astype("u1")),
        },
        "triggers": trigger_summary(triggers, trigger_base),
    }
    print(json.dumps(result))


def trigger_summary(triggers, base):
    """Count, edges, Σt and edges per channel of faery's trigger records."""
    summary = {"count": 0, "rising": 0, "falling": 0, "sum_t_us": 0, "channels": {}}
    if not triggers:
        return summary
    tr = np.concatenate(triggers)
    names = tr.dtype.names
    t = tr["t"].astype(np.int64) + base
    if "payload" in names:
        # faery decodes every .dat record with the CD layout (x 14 bits, y 14 bits, payload 4
        # bits); an EventExtTrigger word is p[3:0] and id[31:26] of the same 32 bits.
        word = (
            tr["x"].astype(np.uint64)
            | (tr["y"].astype(np.uint64) << np.uint64(14))
            | (tr["payload"].astype(np.uint64) << np.uint64(28))
        )
        channel = (word >> np.uint64(26)).astype(int)
        rising = (word & np.uint64(0xF)).astype(bool)
    else:
        channel = tr["source"].astype(int)
        rising = tr["rising"].astype(bool)
    summary["count"] = int(len(tr))
    summary["rising"] = int(np.count_nonzero(rising))
    summary["falling"] = int(len(tr) - np.count_nonzero(rising))
    summary["sum_t_us"] = str(int(sum(int(v) for v in t)))
    for c in sorted(set(channel.tolist())):
        mask = channel == c
        summary["channels"][str(c)] = {
            "rising": int(np.count_nonzero(rising & mask)),
            "falling": int(np.count_nonzero(~rising & mask)),
        }
    return summary


if __name__ == "__main__":
    main()
