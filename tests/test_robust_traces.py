"""The trace readers take any file: one line and exit status 2, promptly, in bounded memory.

``schemabot render`` and ``schemabot view`` read recordings through ``view.state``,
``schemabot export`` and scripts through ``runtime.trace.trace_lines`` (``read_trace``), which
the view's reader uses too.
A damaged gzip stream, a device (/dev/zero), a FIFO, a folder, a gzip bomb, a line that never
ends: each is refused in one line.  The property-based tests (hypothesis, bounded by the
profile in conftest.py) flip, cut and splice the bytes of a real recording, plain and gzip,
and hold the contract: a valid episode, or one line and exit 2; never a traceback.
"""

from __future__ import annotations

import os
import zlib

import pytest
from hypothesis import given
from hypothesis import strategies as st

from benchmarks.render_memory import command_peak
from runtime import RunOptions, load_scenario, run_scenario
from runtime.cli import main
from runtime.errors import InputError
from runtime.trace import read_trace
from view.state import read_trace as read_episode

WAIT = 120.0  # [s] wall: a backstop for a reader that hangs, not a pace
READER_RSS_LIMIT = 250 << 20  # [bytes] a refused file costs no more than the reader's imports and a little


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A short recording of the random controller, plain and gzip."""
    folder = tmp_path_factory.mktemp("recording")
    paths = {}
    for name in ("run.jsonl", "run.jsonl.gz"):
        path = folder / name
        scenario = load_scenario("random", {"scenario.duration": 0.5})
        run_scenario(scenario, RunOptions(handle_sigint=False, record=str(path)))
        paths[name] = path.read_bytes()
    return paths


def one_line_exit_2(capsys, argv: list[str]) -> str:
    try:
        code = main(argv)
    except SystemExit as exit_:
        code = int(exit_.code)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err and err.startswith(f"schemabot {argv[0]}: error: "), err
    return err


def flipped(data: bytes, count: int, seed: int) -> bytes:
    """``data`` with ``count`` bytes (after the gzip header) replaced, deterministically."""
    out = bytearray(data)
    step = max(1, (len(out) - 20) // (count + 1))
    for i in range(count):
        at = 20 + (seed * 7919 + i * step) % (len(out) - 20)
        out[at] ^= 0x5A
    return bytes(out)


@pytest.mark.parametrize("command", ["render", "view"])
def test_a_gzip_recording_with_20_bytes_flipped_is_one_line_naming_it_damaged(recording, tmp_path, capsys, command):
    path = tmp_path / "damaged.jsonl.gz"
    path.write_bytes(flipped(recording["run.jsonl.gz"], 20, 1))
    argv = [command, str(path)] + (["--out", str(tmp_path / "clip.gif")] if command == "render" else [])
    err = one_line_exit_2(capsys, argv)
    assert "damaged" in err or "not" in err, err
    assert not (tmp_path / "clip.gif").exists()


@pytest.mark.parametrize("command", ["render", "view"])
@pytest.mark.parametrize("special", ["/dev/zero", "/dev/null", "fifo", "folder"])
def test_a_device_a_fifo_or_a_folder_is_refused_without_being_read(tmp_path, capsys, command, special):
    if special == "fifo":
        path = str(tmp_path / "fifo")
        os.mkfifo(path)  # opened without blocking and refused: no writer needed, no hang
    elif special == "folder":
        path = str(tmp_path)
    else:
        path = special
    argv = [command, path] + (["--out", str(tmp_path / "clip.gif")] if command == "render" else [])
    err = one_line_exit_2(capsys, argv)
    assert "not a regular file" in err or "is a directory" in err, err


def bomb(path, chunk: bytes, size: int) -> None:
    """A gzip file that inflates to ``size`` bytes of ``chunk`` repeated (written in slices)."""
    compressor = zlib.compressobj(9, zlib.DEFLATED, 31)  # 31: a gzip header and trailer
    block = chunk * ((1 << 20) // len(chunk))
    with open(path, "wb") as out:
        for _ in range(size // len(block)):
            out.write(compressor.compress(block))
        out.write(compressor.flush())


@pytest.mark.slow
@pytest.mark.parametrize(
    "kind, chunk",
    [("zeros", b"\0"), ("one endless line", b"{" + b"9" * 63), ("empty lines", b"\n"), ("tiny objects", b"{}\n")],
)
def test_a_gzip_bomb_is_refused_in_one_line_and_bounded_memory(tmp_path, kind, chunk):
    path = tmp_path / "bomb.jsonl.gz"
    bomb(path, chunk, 1 << 30)  # 1 GiB inflated, ~1 MB on disk
    code, _, err, peak = command_peak(["render", str(path), "--out", str(tmp_path / "clip.gif")], timeout=WAIT)
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert peak < READER_RSS_LIMIT, f"{kind}: peak RSS {peak / 2**20:.0f} MiB"
    assert not (tmp_path / "clip.gif").exists()


def test_the_script_reader_refuses_what_the_view_refuses_in_one_input_error(recording, tmp_path):
    damaged = tmp_path / "damaged.jsonl.gz"
    damaged.write_bytes(flipped(recording["run.jsonl.gz"], 20, 2))
    for path in (damaged, "/dev/zero", tmp_path):
        with pytest.raises(InputError):
            list(read_trace(path))
    plain = tmp_path / "run.jsonl"
    plain.write_bytes(recording["run.jsonl"])
    assert [e["seq"] for e in read_trace(plain)][:2] == [0, 1]


# -- property-based: a mutated recording ------------------------------------------------------


@st.composite
def mutated_recordings(draw):
    compressed = draw(st.booleans())
    name = "run.jsonl.gz" if compressed else "run.jsonl"
    how = draw(st.sampled_from(["flip", "cut", "splice", "repeat"]))
    return name, how, draw(st.integers(0, 2**32 - 1)), draw(st.integers(1, 64)), draw(st.binary(max_size=64))


def mutate(data: bytes, how: str, seed: int, count: int, extra: bytes) -> bytes:
    at = seed % max(1, len(data))
    if how == "flip":
        return flipped(data, count, seed)
    if how == "cut":
        return data[:at]
    if how == "splice":
        return data[:at] + extra + data[at:]
    return data[:at] + data[at : at + count * 97] * 3 + data[at:]  # a stretch repeated


@given(mutation=mutated_recordings())
def test_property_a_mutated_recording_is_an_episode_or_one_input_error_line(recording, tmp_path, capsys, mutation):
    name, how, seed, count, extra = mutation
    path = tmp_path / name
    path.write_bytes(mutate(recording[name], how, seed, count, extra))
    try:
        episode = read_episode(path)
    except InputError as exc:
        assert "\n" not in str(exc) and str(exc).isprintable()
    else:
        assert episode.ticks >= 1
    try:
        events = list(read_trace(path))
    except InputError as exc:
        assert "\n" not in str(exc)
    else:
        assert all(isinstance(e, dict) for e in events)
    for argv, out in (
        (["render", str(path), "--fps", "4", "--size", "32x32"], tmp_path / "clip.gif"),
        (["export", str(path)], tmp_path / "run.mcap"),
    ):
        try:
            code = main([*argv, "--out", str(out)])
        except SystemExit as exit_:
            code = int(exit_.code)
        err = capsys.readouterr().err
        assert code in (0, 2) and "Traceback" not in err, err
        if code == 2:
            assert err.count("\n") == 1 and not out.exists(), err
        out.unlink(missing_ok=True)
