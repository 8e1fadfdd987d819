"""evshutter: event files, sequences, rolling-shutter correction and simulation on numpy
arrays, with the Rust core of the `evshutter` command-line tool.

Events are dicts of numpy columns: ``t`` (int64 µs), ``x``, ``y`` (uint16), ``on`` (bool).
"""
import json as _json

from ._evshutter import (  # noqa: F401
    HDF5,
    Sequence,
    correct,
    digests,
    fnf,
    load_image,
    read,
    save_png,
    simulate,
    simulate_frames,
    voxel_grid,
    windows,
    write,
)
from ._evshutter import inspect_json as _inspect_json


def inspect(path, format=None, geometry=None):
    """What ``evshutter inspect --json`` prints for an event file, as a dict."""
    return _json.loads(_inspect_json(path, format, geometry))


__all__ = [
    "HDF5",
    "Sequence",
    "correct",
    "digests",
    "fnf",
    "inspect",
    "load_image",
    "read",
    "save_png",
    "simulate",
    "simulate_frames",
    "voxel_grid",
    "windows",
    "write",
]
