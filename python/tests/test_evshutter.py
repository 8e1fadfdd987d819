"""The Python package against the CLI: same digests, same corrected image to the last bit,
and bad input raised as Python exceptions that name the argument.

Needs the evshutter binary (EVSHUTTER_BIN, default target/debug/evshutter, which
`cargo test` builds) and, for the EVK4 test, ../shared/data; each test skips with a message
when what it needs is absent.
"""
import json
import os
import pathlib
import subprocess

import numpy as np
import pytest

import evshutter

ROOT = pathlib.Path(__file__).resolve().parents[2]
EVK4 = ROOT.parent / "shared" / "data" / "events" / "evt3_evk4_imx636_hd_10p8s.raw"
EVT2 = ROOT.parent / "shared" / "data" / "events" / "evt2_gen3_vga_96ms.raw"


def cli():
    path = pathlib.Path(os.environ.get("EVSHUTTER_BIN", ROOT / "target" / "debug" / "evshutter"))
    if not path.exists():
        pytest.skip(f"{path} is absent: build the CLI (cargo build) or set EVSHUTTER_BIN")
    return path


def shared(path):
    if not path.exists():
        pytest.skip(f"{path} is absent (the shared data set is not part of a fresh clone)")
    return path


def small_events(n=1000, seed=3):
    rng = np.random.default_rng(seed)
    return {
        "t": np.sort(rng.integers(0, 50_000, n)).astype(np.int64),
        "x": rng.integers(0, 64, n).astype(np.uint16),
        "y": rng.integers(0, 48, n).astype(np.uint16),
        "on": rng.integers(0, 2, n).astype(bool),
    }


def test_evk4_digests_equal_the_cli_inspect():
    path = shared(EVK4)
    ev = evshutter.read(path)
    assert ev["t"].dtype == np.int64 and ev["x"].dtype == np.uint16 and ev["on"].dtype == bool
    assert len(ev["t"]) == 1_218_618
    assert (ev["width"], ev["height"], ev["format"]) == (1280, 720, "evt3")
    out = subprocess.run([cli(), "inspect", "--json", path], check=True, capture_output=True, text=True)
    expected = json.loads(out.stdout)["digests"]
    assert evshutter.digests(ev) == expected
    assert evshutter.inspect(path)["digests"] == expected
    # The reference digest of shared/data/README.md (faery's test suite).
    assert expected["t"] == "5844f7335f33b60910c5956fac9a6b169414a54f2da8ca2c6d17012d"


def test_windows_stream_the_same_events_in_time_order():
    path = shared(EVT2)
    whole = evshutter.read(path)
    parts = list(evshutter.windows(path, 10_000))
    assert len(parts) >= 9
    for w in parts:
        assert w["t1"] - w["t0"] == 10_000
        assert np.all((w["t"] >= w["t0"]) & (w["t"] < w["t1"]))
    for key in ("t", "x", "y", "on"):
        assert np.array_equal(np.concatenate([w[key] for w in parts]), whole[key])


@pytest.mark.parametrize("name", ["a.raw", "b.evt2", "c_td.dat", "d.csv"])
def test_write_then_read_is_lossless(tmp_path, name):
    ev = small_events()
    triggers = {
        "t": np.array([10, 20_000], dtype=np.int64),
        "channel": np.array([0, 0], dtype=np.uint8),
        "rising": np.array([True, False]),
    }
    path = tmp_path / name
    evshutter.write(path, ev, geometry=(64, 48), triggers=triggers)
    back = evshutter.read(path, geometry=(64, 48))
    for key in ("t", "x", "y", "on"):
        assert np.array_equal(back[key], ev[key]), key
    for key in ("t", "channel", "rising"):
        assert np.array_equal(back["triggers"][key], triggers[key]), key
    assert evshutter.digests(back) == evshutter.digests(ev)


@pytest.mark.skipif(not evshutter.HDF5, reason="built without the hdf5 feature")
def test_hdf5_round_trip_and_h5py_reads_it(tmp_path):
    ev = small_events(5000)
    path = tmp_path / "ev.h5"
    evshutter.write(path, ev, geometry=(64, 48))
    back = evshutter.read(path)
    assert back["format"] == "hdf5" and (back["width"], back["height"]) == (64, 48)
    assert evshutter.digests(back) == evshutter.digests(ev)
    h5py = pytest.importorskip("h5py")
    with h5py.File(path, "r") as f:
        assert f["events/t"].dtype == np.uint32
        assert np.array_equal(f["events/t"][:].astype(np.int64) + f["t_offset"][()], ev["t"])


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "seq"
    # 240 px: at 160 the demo scene moves too little for `warp` to accept any motion (its RS
    # image is already at 40 dB), so the warp case would compare two unchanged images.
    report = evshutter.simulate(out, scene="demo", frames=1, width=240, seed=2, events="clean")
    assert report["frames"] == 1 and report["events"] > 0
    return evshutter.Sequence(out)


@pytest.mark.parametrize("method", ["integrate", "warp"])
def test_correct_equals_the_cli_to_the_last_bit(tmp_path, simulated, method):
    seq = simulated
    frame_png = seq.events_path.parent / seq.frames[0]["file"]
    timing = seq.timing(0)
    contrast, log_eps = seq.event_model()
    cli_png = tmp_path / "cli.png"
    subprocess.run(
        [cli(), "correct", "--rs", frame_png, "--events", seq.events_path, "--transfer", seq.transfer,
         "--row0-us", str(timing["row0_us"]), "--readout-us", str(timing["readout_us"]),
         "--exposure-us", str(timing["exposure_us"]), "--contrast", repr(contrast),
         "--log-eps", repr(log_eps), "--method", method, "-o", cli_png],
        check=True, capture_output=True,
    )
    rs = evshutter.load_image(frame_png, seq.transfer)
    assert np.array_equal(rs, seq.frame(0))
    events = evshutter.read(seq.events_path)
    gs = evshutter.correct(rs, events, timing, method=method, t_ref="middle",
                           contrast=contrast, log_eps=log_eps)
    assert gs.dtype == np.float32 and gs.shape == rs.shape
    assert not np.array_equal(gs, rs), "the correction changed nothing"
    py_png = tmp_path / "py.png"
    evshutter.save_png(py_png, gs, transfer=seq.transfer)
    assert py_png.read_bytes() == cli_png.read_bytes()
    # A window read through the seek index gives the same image as the whole file.
    lo = min(timing["row0_us"] - timing["exposure_us"], seq.frames[0]["exposure_start_us"])
    hi = timing["row0_us"] + timing["readout_us"] + timing["exposure_us"] + 1
    window = seq.events(lo, hi)
    again = evshutter.correct(rs, window, timing, method=method, contrast=contrast, log_eps=log_eps)
    assert np.array_equal(again, gs)


def test_bad_input_raises_exceptions_naming_the_argument(tmp_path):
    ev = small_events(10)
    with pytest.raises(FileNotFoundError, match=r"^path: .*nope\.raw"):
        evshutter.read(tmp_path / "nope.raw")
    wrong = dict(ev, t=ev["t"].astype(np.float64))
    with pytest.raises(TypeError, match=r"events\['t'\]: expected .* int64, got float64"):
        evshutter.digests(wrong)
    unsorted = dict(ev, t=ev["t"][::-1].copy())
    with pytest.raises(ValueError, match=r"events\['t'\]: not sorted"):
        evshutter.write(tmp_path / "u.raw", unsorted, geometry=(64, 48))
    short = dict(ev, x=ev["x"][:5])
    with pytest.raises(ValueError, match=r"events: 'x' has 5 values but 't' has 10"):
        evshutter.digests(short)
    with pytest.raises(TypeError, match=r"events: expected a dict"):
        evshutter.digests([1, 2, 3])
    with pytest.raises(ValueError, match=r"^path: .*lies outside the geometry 8x8"):
        evshutter.write(tmp_path / "g.raw", ev, geometry=(8, 8))
    rs = np.zeros((48, 64), np.float32)
    timing = {"row0_us": 0, "readout_us": 1000}
    with pytest.raises(TypeError, match=r"^rs: expected a numpy array of float32"):
        evshutter.correct(rs.astype(np.float64), ev, timing, contrast=0.2)
    with pytest.raises(ValueError, match=r"^method: "):
        evshutter.correct(rs, ev, timing, method="magic", contrast=0.2)
    with pytest.raises(ValueError, match=r"^contrast: "):
        evshutter.correct(rs, ev, timing)
    with pytest.raises(ValueError, match=r"^timing: no 'readout_us'"):
        evshutter.correct(rs, ev, {"row0_us": 0}, contrast=0.2)
    with pytest.raises(ValueError, match=r"^window_us: "):
        evshutter.windows(tmp_path / "x.raw", 0)
    with pytest.raises(FileNotFoundError, match=r"^path: "):
        evshutter.Sequence(tmp_path / "no-sequence")


def test_the_readme_example_runs_as_written(capsys):
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Python\n", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    assert len(code.strip().splitlines()) == 5
    exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out
    assert printed.startswith("(") and " float32 " in printed, printed
