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


def fnf_reference(ev, row0_us, row_us, t_ref):
    """Filter and Flip written out in numpy (identity alignment, rows `row_us` apart)."""
    row_mid = row0_us + ev["y"].astype(np.int64) * row_us
    t = ev["t"]
    after = (t >= t_ref) & (t <= row_mid)
    before = (t < t_ref) & (t >= row_mid)
    keep = after | before
    flipped = before[keep]
    return {
        "t": np.where(flipped, 2 * t_ref - t[keep], t[keep]),
        "x": ev["x"][keep].astype(np.float32),
        "y": ev["y"][keep].astype(np.float32),
        "on": ev["on"][keep] ^ flipped,
        "flipped": flipped,
        "span_us": np.abs(row_mid[keep] - t_ref),
    }


def test_fnf_and_voxel_grid_equal_the_method_written_out_in_numpy():
    w, h, row_us = 64, 48, 100
    timing = {"row0_us": 10_000, "readout_us": (h - 1) * row_us, "exposure_us": 0}
    rng = np.random.default_rng(5)
    n = 20_000
    # Odd times (rows and t_refs are at even µs), so no event sits on a window's edge.
    t = np.sort(rng.integers(4_500, 8_000, n)).astype(np.int64) * 2 + 1
    ev = {"t": t, "x": rng.integers(0, w, n).astype(np.uint16),
          "y": rng.integers(0, h, n).astype(np.uint16), "on": rng.integers(0, 2, n).astype(bool)}
    expected_refs = {"middle": 10_000 + (h - 1) // 2 * row_us, "first": 10_000,
                     "last": 10_000 + (h - 1) * row_us, 1_234: 11_234}
    for t_ref, t_ref_us in expected_refs.items():
        out = evshutter.fnf(ev, timing, (w, h), t_ref=t_ref)
        assert out["t_ref_us"] == t_ref_us
        ref = fnf_reference(ev, 10_000, row_us, t_ref_us)
        assert out["kept"] == len(ref["t"]) > 1000
        assert out["flipped_count"] == int(ref["flipped"].sum())
        for key in ("t", "x", "y", "on", "flipped", "span_us"):
            assert np.array_equal(out[key], ref[key]), (t_ref, key)
        assert np.all(out["t"] >= t_ref_us)
        # The voxel grid (Zhu et al.: linear in time, bin 0 at t_ref, global window).
        bins = 5
        grid = evshutter.voxel_grid(ev, timing, (w, h), bins=bins, t_ref=t_ref)
        assert grid.shape == (bins, h, w) and grid.dtype == np.float32
        expected = np.zeros((bins, h, w), np.float64)
        ts = (bins - 1) * (ref["t"] - t_ref_us) / out["max_span_us"]
        p = np.where(ref["on"], 1.0, -1.0)
        for b in range(bins):
            np.add.at(expected[b], (ref["y"].astype(int), ref["x"].astype(int)),
                      p * np.maximum(0.0, 1.0 - np.abs(b - ts)))
        assert np.allclose(grid, expected, atol=1e-4)
    per_row = evshutter.voxel_grid(ev, timing, (w, h), bins=3, window="per_row")
    assert np.abs(per_row[-1]).sum() > 0
    normed = evshutter.voxel_grid(ev, timing, (w, h), norm="nonzero_mean_std", spatial="bilinear")
    nz = normed[normed != 0]
    assert abs(nz.mean()) < 1e-3 and abs(nz.std() - 1) < 1e-3


def gs_frames(frames=9, w=96, h=64):
    rng = np.random.default_rng(11)
    big = rng.random((h, w + frames + 8)).astype(np.float32)
    # A texture smooth enough for optical flow: one 3×3 box blur.
    for _ in range(1):
        k = np.ones(3) / 3
        big = np.apply_along_axis(lambda r: np.convolve(r, k, mode="same"), 1, big)
        big = np.apply_along_axis(lambda c: np.convolve(c, k, mode="same"), 0, big)
    big = (0.1 + 0.8 * (big - big.min()) / (big.max() - big.min())).astype(np.float32)
    return [np.ascontiguousarray(big[:, 4 + k:4 + k + w]) for k in range(frames)]


def test_simulate_frames_from_numpy_equals_the_cli_on_the_same_frames(tmp_path):
    frames = gs_frames()
    times = [k * 2_000 for k in range(len(frames))]
    folder = tmp_path / "gs"
    folder.mkdir()
    for k, f in enumerate(frames):
        evshutter.save_png(folder / f"{k:03}.png", f, transfer="linear", bits=16)
    (folder / "timestamps.txt").write_text("".join(f"{t}\n" for t in times))
    args = dict(fps=200.0, readout_us=3_000, exposure_us=1_000, events="clean", contrast=0.1, seed=4)
    py_seq = tmp_path / "py"
    # The PNGs hold 16-bit codes of the arrays: read back, the same frames the CLI sees.
    arrays = [evshutter.load_image(folder / f"{k:03}.png", "linear") for k in range(len(frames))]
    report = evshutter.simulate_frames(py_seq, arrays, timestamps=times, **args)
    assert report["frames"] >= 2 and report["events"] > 1000
    assert (report["width"], report["height"]) == (96, 64)
    assert report["latent_frames"] > len(frames)
    seq = evshutter.Sequence(py_seq)
    assert len(seq.frames) == report["frames"]
    folder_seq = tmp_path / "folder"
    again = evshutter.simulate_frames(folder_seq, folder, transfer="linear", **args)
    cli_seq = tmp_path / "cli"
    subprocess.run(
        [cli(), "simulate", "--frames", folder, "--transfer", "linear", "--fps", "200",
         "--readout-us", "3000", "--exposure-us", "1000", "--events", "clean", "--contrast", "0.1",
         "--seed", "4",
         "-o", cli_seq, "--no-fsync"],
        check=True, capture_output=True,
    )
    digests = [evshutter.digests(evshutter.read(evshutter.Sequence(p).events_path))
               for p in (py_seq, folder_seq, cli_seq)]
    assert digests[0] == digests[1] == digests[2]
    assert again["frames"] == report["frames"]
    assert np.array_equal(evshutter.Sequence(cli_seq).frame(0), seq.frame(0))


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
    with pytest.raises(ValueError, match=r"^frame_size: 0x48"):
        evshutter.fnf(ev, timing, (0, 48))
    with pytest.raises(ValueError, match=r"^frame_size: 70000x48: width and height must be 1..=65535"):
        evshutter.fnf(ev, timing, (70_000, 48))
    with pytest.raises(ValueError, match=r"^frame_size: 60000x60000 with 5 bins"):
        evshutter.voxel_grid(ev, timing, (60_000, 60_000))
    with pytest.raises(ValueError, match=r"^bins: 0"):
        evshutter.voxel_grid(ev, timing, (64, 48), bins=0)
    with pytest.raises(ValueError, match=r"^window: \"magic\": expected one of global"):
        evshutter.voxel_grid(ev, timing, (64, 48), window="magic")
    with pytest.raises(ValueError, match=r"^t_ref: "):
        evshutter.fnf(ev, timing, (64, 48), t_ref="nowhere")
    frame = np.zeros((8, 8), np.float32)
    with pytest.raises(ValueError, match=r"^timestamps: 1 times for 2 frames"):
        evshutter.simulate_frames(tmp_path / "s", [frame, frame], timestamps=[0])
    with pytest.raises(ValueError, match=r"^timestamps: a list of frames needs"):
        evshutter.simulate_frames(tmp_path / "s", [frame, frame])
    with pytest.raises(TypeError, match=r"^frames\[1\]: expected a numpy array of float32"):
        evshutter.simulate_frames(tmp_path / "s", [frame, frame.astype(np.float64)], timestamps=[0, 1000])


def test_the_readme_example_runs_as_written(capsys):
    readme = (ROOT / "README.md").read_text()
    section = readme.split("## Python\n", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    assert len(code.strip().splitlines()) == 5
    exec(compile(code, "README.md", "exec"), {})
    printed = capsys.readouterr().out
    assert printed.startswith("(") and " float32 " in printed, printed
