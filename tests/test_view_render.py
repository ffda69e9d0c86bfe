"""Clips and replays of recordings: what `schemabot render` draws, what the trace reader refuses."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from PIL import Image

from runtime import RunOptions, load_scenario, run_scenario
from runtime.cli import main
from view.frame import COLOURS, hex_rgb, offscreen_markers, world_to_pixel
from view.state import read_trace
from world import TICK_SECONDS

DURATION = 4.0  # [s] simulated
RENDER_RSS_LIMIT = 300 << 20  # [bytes] a clip of a 600 s recording is drawn in less (docs/benchmarks.md)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A short continuous-leaky run recorded with its region values, and its summary."""
    path = tmp_path_factory.mktemp("recording") / "run.jsonl"
    scenario = load_scenario(
        "continuous-leaky", {"scenario.duration": DURATION, "controller.publish_region_values": True}
    )
    result = run_scenario(scenario, RunOptions(handle_sigint=False, record=str(path)))
    assert result.outcome == "completed"
    return path, result.summary


def raw_poses(path) -> dict[int, tuple[float, float, float]]:
    poses = {}
    for line in path.read_text().splitlines():
        event = json.loads(line)
        if event["topic"] == "raw.prey":
            poses[event["payload"]["tick"]] = tuple(event["payload"]["robot"])
    return poses


def test_the_episode_of_a_recording_has_every_tick_and_the_runs_accumulated_reward_and_counts(recording):
    path, summary = recording
    episode = read_trace(path)
    assert episode.ticks == round(DURATION / TICK_SECONDS)
    assert round(episode.total, 6) == summary["accumulated_reward"]
    kinds = [m.kind for m in episode.moments]
    assert kinds.count("eaten") == summary["prey_eaten"] and kinds.count("catch") == summary["predator_catches"]
    assert kinds.count("action") == summary["actions"]
    assert episode.regions_seen and all(v is not None for v in episode.region_values)


def test_a_gif_has_one_frame_per_step_of_its_size_and_shows_the_robot_where_the_trace_has_it(
    recording, tmp_path, capsys
):
    path, _ = recording
    out = tmp_path / "clip.gif"
    assert (
        main(["render", str(path), "--out", str(out), "--from", "1", "--to", "3", "--fps", "10", "--size", "200x160"])
        == 0
    )
    gif = Image.open(out)
    assert gif.n_frames == 21 and gif.size == (200, 160)
    episode = read_trace(path)
    poses = raw_poses(path)
    for index in (0, 20):
        gif.seek(index)
        frame = np.asarray(gif.convert("RGB"))
        tick = round((1.0 + index / 10) / TICK_SECONDS)
        x, y, _ = poses[tick]
        column, row = world_to_pixel(episode.frame_state(tick), (200, 160), x, y)
        drawn = frame[int(row), int(column)].astype(int)
        assert np.abs(drawn - hex_rgb(COLOURS["robot"])).max() <= 12  # the GIF's palette is shared
    assert "wrote" in capsys.readouterr().err


def test_an_mp4_needs_ffmpeg_and_says_so_in_one_line(recording, tmp_path, capsys, monkeypatch):
    path, _ = recording
    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert main(["render", str(path), "--out", str(tmp_path / "clip.mp4")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("schemabot render: error: --out ") and "ffmpeg" in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed")
def test_an_mp4_is_written_when_ffmpeg_is_there(recording, tmp_path):
    path, _ = recording
    out = tmp_path / "clip.mp4"
    assert main(["render", str(path), "--out", str(out), "--to", "1", "--size", "120x120"]) == 0
    assert out.stat().st_size > 0


def bad_inputs(path, tmp_path):
    text = path.read_text()
    lines = text.splitlines(keepends=True)
    truncated = tmp_path / "truncated.jsonl"
    truncated.write_text("".join(lines[:200]) + lines[200][:40])
    garbage = tmp_path / "garbage.jsonl"
    garbage.write_bytes(b"\x00\xff\xfe not a trace at all\n")
    headless = tmp_path / "other-format.jsonl"  # a JSON-lines file of something else
    headless.write_text("".join(lines[1:50]))
    empty = tmp_path / "empty.jsonl"
    empty.write_text("")
    return {
        "truncated": ([str(truncated), "--out", str(tmp_path / "a.gif")], "truncated"),
        "garbage": ([str(garbage), "--out", str(tmp_path / "b.gif")], "not"),
        "another format": ([str(headless), "--out", str(tmp_path / "c.gif")], "not a schemabot recording"),
        "empty": ([str(empty), "--out", str(tmp_path / "d.gif")], "empty"),
        "missing": ([str(tmp_path / "none.jsonl"), "--out", str(tmp_path / "e.gif")], "does not exist"),
        "--from past the end": ([str(path), "--out", str(tmp_path / "f.gif"), "--from", "99"], "past the end"),
        "unwritable --out": ([str(path), "--out", str(tmp_path / "no" / "such" / "g.gif")], "does not exist"),
        "--out a directory": ([str(path), "--out", str(tmp_path)], "expected a .gif or .mp4"),
        "--size": ([str(path), "--out", str(tmp_path / "h.gif"), "--size", "big"], "WIDTHxHEIGHT"),
    }


@pytest.mark.parametrize(
    "case",
    [
        "truncated",
        "garbage",
        "another format",
        "empty",
        "missing",
        "--from past the end",
        "unwritable --out",
        "--out a directory",
        "--size",
    ],
)
def test_bad_input_to_render_is_one_line_exit_2_and_writes_nothing(recording, tmp_path, capsys, case):
    path, _ = recording
    argv, expected = bad_inputs(path, tmp_path)[case]
    before = set(tmp_path.rglob("*"))
    assert cli(["render", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("schemabot render: error: ") and expected in err and err.count("\n") == 1, err
    assert set(tmp_path.rglob("*")) == before


def test_view_refuses_a_trace_of_another_system_in_one_line(tmp_path, capsys):
    import sys

    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
    from toy_system import TOY

    from runtime import register_system, scenario_from_table, unregister_system

    register_system(TOY)
    try:
        path = tmp_path / "toy.jsonl"
        table = {"scenario": {"system": "toy", "seed": 1, "duration": 0.5}, "toy": {}}
        run_scenario(
            scenario_from_table(table, name="toy", source="toy.toml"), RunOptions(handle_sigint=False, record=str(path))
        )
    finally:
        unregister_system("toy")
    assert main(["view", str(path)]) == 2
    err = capsys.readouterr().err
    assert err == f"schemabot view: error: trace {path}: a trace of system 'toy'; the view draws the robot system's\n"


def cli(argv: list[str]) -> int:
    """The exit status of ``schemabot ARGV`` (argparse's errors exit through SystemExit)."""
    try:
        return main(argv)
    except SystemExit as exit_:
        return int(exit_.code)


def gif_durations(path) -> list[int]:
    gif = Image.open(path)
    durations = []
    for index in range(gif.n_frames):
        gif.seek(index)
        durations.append(gif.info["duration"])  # [ms], whole hundredths of a second in a GIF
    return durations


@pytest.mark.parametrize("fps", [15.0, 10.0, 24.0])
def test_a_gifs_frames_last_one_over_fps_and_the_clip_never_drifts(recording, tmp_path, fps):
    path, _ = recording
    out = tmp_path / "clip.gif"
    assert main(["render", str(path), "--out", str(out), "--fps", f"{fps:g}", "--size", "64x64"]) == 0
    durations = gif_durations(out)
    count = int((DURATION - TICK_SECONDS) * fps + 1e-9) + 1
    assert len(durations) == count  # no frame is the same picture as the one before it here
    elapsed = 0
    for n, duration in enumerate(durations, start=1):
        elapsed += duration
        assert elapsed == 10 * round(n * 100 / fps)  # [ms]: each frame ends on the hundredth nearest its time
    assert abs(elapsed / count - 1000 / fps) < 1000 / fps * 0.01


def test_a_gif_faster_than_50_fps_is_refused_in_one_line(recording, tmp_path, capsys):
    path, _ = recording
    assert main(["render", str(path), "--out", str(tmp_path / "clip.gif"), "--fps", "60"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("schemabot render: error: --fps 60: a GIF shows at most 50 frames per second")
    assert not list(tmp_path.iterdir())


@pytest.mark.slow
def test_rendering_a_600_s_recording_streams_its_frames_in_bounded_memory(tmp_path):
    """Before: every frame was kept until the GIF was written (600 frames: ~510 MB, a 15 fps clip
    of 600 s ~5 GB).  Now a frame is encoded as soon as it is drawn and the recording is read
    keeping a few seconds: the peak is that of the reader and the drawing."""
    from benchmarks.render_memory import command_peak

    recording = tmp_path / "run.jsonl.gz"
    scenario = load_scenario("random", {"scenario.duration": 600.0})
    run_scenario(scenario, RunOptions(handle_sigint=False, record=str(recording)))
    out = tmp_path / "clip.gif"
    code, _, err, peak = command_peak(["render", str(recording), "--out", str(out), "--fps", "1"], timeout=600)
    assert code == 0, err
    assert peak < RENDER_RSS_LIMIT, f"peak RSS {peak / 2**20:.0f} MiB"
    assert len(gif_durations(out)) == 600 and "600 frames" in err


def test_a_default_recording_carries_the_region_values_and_changes_nothing_in_the_run(tmp_path):
    """Before: a replay's heatmap was grey unless the run was recorded with publish_region_values."""
    exact_path = tmp_path / "exact.jsonl"
    exact = run_scenario(
        load_scenario("continuous-leaky", {"scenario.duration": 2.0, "controller.publish_region_values": True}),
        RunOptions(handle_sigint=False, record=str(exact_path)),
    )
    noted_path = tmp_path / "noted.jsonl.gz"
    scenario = load_scenario("continuous-leaky", {"scenario.duration": 2.0})
    noted = run_scenario(scenario, RunOptions(handle_sigint=False, record=str(noted_path)))
    unrecorded = run_scenario(scenario, RunOptions(handle_sigint=False))
    volatile = ("wall_seconds", "cpu_seconds", "speed")
    assert {k: v for k, v in noted.summary.items() if k not in volatile} == {
        k: v for k, v in unrecorded.summary.items() if k not in volatile
    }  # recording the regions adds no message to the run
    assert noted.summary["accumulated_reward"] == exact.summary["accumulated_reward"]
    replay, reference = read_trace(noted_path), read_trace(exact_path)
    assert replay.regions_seen and replay.ticks == reference.ticks
    for index in range(replay.ticks):
        values, truth = replay.region_values[index], reference.region_values[index]
        assert values is not None
        known = [r for r, v in enumerate(truth) if not np.isnan(v)]
        assert [r for r, v in enumerate(values) if not np.isnan(v)] == known
        if known:
            span = max(truth[r] for r in known) - min(truth[r] for r in known)
            best = max(known, key=lambda r: truth[r])
            assert values[best] == max(truth[r] for r in known)  # the best region's value is exact
            assert max(abs(values[r] - truth[r]) for r in known) <= span / 254 / 2 + 1e-12  # 256 levels


def test_recording_the_regions_can_be_turned_off(tmp_path):
    path = tmp_path / "off.jsonl"
    scenario = load_scenario("continuous-leaky", {"scenario.duration": 1.0, "controller.record_region_values": False})
    run_scenario(scenario, RunOptions(handle_sigint=False, record=str(path)))
    assert "recording.regions" not in path.read_text() and not read_trace(path).regions_seen


def record_a_run_leaving_the_region(path, beyond: float) -> None:
    """Record 50 s of continuous-leaky at the first seed whose robot goes ``beyond`` [m] past the
    region's edge: found, not pinned, since which seeds wander depends on the world and the model."""
    for seed in range(1, 21):
        scenario = load_scenario("continuous-leaky", {"scenario.duration": 50.0, "scenario.seed": seed})
        run_scenario(scenario, RunOptions(handle_sigint=False, record=str(path)))
        episode = read_trace(path)
        half = episode.params.region_half_size
        if any(max(abs(v) for v in pose[:2]) > half + beyond for pose in episode.poses):
            return
    raise AssertionError(f"no robot of seeds 1-20 goes {beyond} m past the region within 50 s")


def test_a_clip_keeps_the_robot_in_the_picture_when_it_leaves_the_region(tmp_path):
    """Before: the clip showed the central region only, and the robot was out of it most of a run."""
    recording = tmp_path / "run.jsonl.gz"
    record_a_run_leaving_the_region(recording, 1.5)
    episode = read_trace(recording)
    half = episode.params.region_half_size
    far = next(k for k in range(episode.ticks) if max(abs(v) for v in episode.poses[k][:2]) > half + 1.5)
    x, y, _ = episode.poses[far]
    for camera, expected in (("fit", []), ("region", ["robot"])):
        out = tmp_path / f"{camera}.gif"
        at = f"{far * TICK_SECONDS:.6f}"
        argv = ["render", str(recording), "--out", str(out), "--from", at, "--to", at, "--camera", camera]
        assert main([*argv, "--size", "240x240"]) == 0
        frame = np.asarray(Image.open(out).convert("RGB"))
        state = episode.frame_state(far, camera=camera)
        assert [m[0] for m in offscreen_markers(state, (240, 240)) if m[0] == "robot"] == expected
        if camera == "fit":
            column, row = world_to_pixel(state, (240, 240), x, y)
            assert np.abs(frame[int(row), int(column)].astype(int) - hex_rgb(COLOURS["robot"])).max() <= 12
