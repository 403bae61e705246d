"""Reading run files safely (postprocess.safe_io) and the manifest of what a run wrote.

The npz reader refuses a decompression bomb from its headers (a 4 MB file declaring a 4 GiB
array, which numpy would allocate and fill), the parsers turn every failure of the standard
library's into one ValueError, and the manifest tells a user's files from a run's.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import support_probe as sp

# --- postprocess.safe_io: bounded npz loading -------------------------------------------------


def test_a_4_gib_bomb_is_refused_from_its_headers(tmp_path):
    """In a process limited to 2 GiB: refused before allocating, in milliseconds."""
    sp.write_npz_bomb(tmp_path / "bomb.npz", "X", S=np.arange(3.0))
    assert (tmp_path / "bomb.npz").stat().st_size < 8 * 2**20
    o = sp.python(
        """
        import time
        from postprocess.safe_io import NpzTooLargeError, load_npz
        t0 = time.perf_counter()
        try:
            load_npz("bomb.npz", 64 * 2**20)
        except NpzTooLargeError as exc:
            print(f"refused in {time.perf_counter() - t0:.3f} s:", exc)
        """,
        cwd=tmp_path,
        timeout=60,
        memory=2 * sp.GiB,
    )
    assert o.rc == 0 and "refused in" in o.out and "4096 MiB" in o.out, str(o)


def test_the_bomb_is_a_valid_npz_that_numpy_loads_whole(tmp_path):
    """The control, at 128 MiB: numpy allocates the whole array from the header."""
    sp.write_npz_bomb(tmp_path / "b.npz", "X", mib=128, S=np.arange(3.0))
    with np.load(tmp_path / "b.npz") as f:
        assert f["X"].shape == (128 * 2**20 // 8,) and not f["X"].any()


def test_load_npz_reads_what_a_run_writes(tmp_path):
    from postprocess.safe_io import DamagedFileError, load_npz

    np.savez_compressed(
        tmp_path / "ok.npz", S=np.linspace(0, 1, 5), X=np.ones((3, 5)), s=np.asarray("fe")
    )
    a = load_npz(tmp_path / "ok.npz", 1e6, shapes={"X": lambda m: (3, m["S"].shape[0])})
    assert a["X"].shape == (3, 5) and str(a["s"]) == "fe"
    with pytest.raises(DamagedFileError, match="expected"):
        load_npz(tmp_path / "ok.npz", 1e6, shapes={"X": lambda m: (4, 5)})
    np.savez(tmp_path / "obj.npz", a=np.array([{1: 2}], dtype=object))
    with pytest.raises(DamagedFileError, match="dtype object"):
        load_npz(tmp_path / "obj.npz", 1e6)
    (tmp_path / "junk.npz").write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(DamagedFileError, match="not a readable"):
        load_npz(tmp_path / "junk.npz", 1e6)


def test_load_npz_reads_a_real_checkpoint(tmp_path):
    part = sp.interrupted_run(
        tmp_path / "D", sp.TINY + ("output.fields=['timeseries','checkpoint']",), k_stop=3
    )
    from postprocess.safe_io import load_npz

    got = load_npz(part / "checkpoint.npz", 2**20)
    want = sp.npz_arrays(part / "checkpoint.npz")
    assert sorted(got) == sorted(want)
    same = [got[k].dtype == want[k].dtype and got[k].tobytes() == want[k].tobytes() for k in want]
    assert all(same)  # (bit for bit: NaN entries too)


# --- postprocess.safe_io ------------------------------------------------------------------


def test_the_parsers_turns_every_parser_failure_into_one_value_error():
    from postprocess.safe_io import ParseError, finite_float, loads_json, loads_toml

    with pytest.raises(ParseError, match="too long"):
        loads_toml("v = " + "1" * 5000, "--set")
    with pytest.raises(ParseError, match="nested too deeply"):
        loads_json(sp.deep_json(), "summary.json")
    with pytest.raises(ParseError, match="not JSON"):
        loads_json("{", "summary.json")
    assert loads_toml("v = " + "1" + "0" * 400, "x")["v"] == 10**400  # (parses: then bounded)
    assert finite_float(10**400) is None and finite_float(True) is None
    assert finite_float(float("inf")) is None and finite_float(3) == 3.0


# --- postprocess.manifest ------------------------------------------------------------------------


def test_a_manifest_tells_the_users_files_from_the_runs(tmp_path):
    from postprocess import manifest

    d = sp.finished_run(tmp_path / "D", sp.TINY + ("output.fields=['timeseries','vtu']",))
    assert manifest.read(d) is not None and manifest.verify(d) == []  # (written on completion)
    (d / "frames" / "holiday.jpg").write_bytes(b"mine")
    assert manifest.verify(d) == ["frames/holiday.jpg"]
    (d / "frames" / "holiday.jpg").unlink()
    with open(d / "scene.toml", "a") as f:
        f.write("# my notes\n")
    assert manifest.verify(d) == ["scene.toml"]
    shutil.rmtree(d)
    d.mkdir()
    (d / "summary.json").write_text("{}")
    assert manifest.verify(d) == ["summary.json"]  # (no manifest: nothing is gyrorod's)


def test_a_manifest_lists_render_outputs_added_later(tmp_path):
    from postprocess import manifest

    d = sp.finished_run(tmp_path / "D", sp.TINY)
    (d / "render").mkdir()
    (d / "render" / "movie.gif").write_bytes(b"GIF89a")
    assert manifest.verify(d) == ["render", "render/movie.gif"]
    manifest.add(d, [d / "render" / "movie.gif"], "gyrorod render")
    assert manifest.verify(d) == []
    (d / "render" / "link.png").symlink_to(tmp_path)
    assert manifest.verify(d) == ["render/link.png"]
