"""The live view's protocol without a browser: a page that pauses, steps and paces a run on the
virtual clock changes when each instant runs, never what happens in it."""

from __future__ import annotations

import json
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from actors.registry import modality_names
from runtime import RunOptions, load_scenario, run_scenario
from view.server import ReplayView
from view.state import read_trace

DURATION = 1.0  # [s] simulated
WAIT = 30.0  # [s] wall: a backstop for a hung run, not a pace
STOP_SECONDS = 5.0  # [s] wall: Ctrl-C stops a server within this, whatever its clients do


def run_with_page(tmp_path, page, duration=DURATION, overrides=None) -> tuple[bytes, dict]:
    """Run continuous-leaky with --view in a thread; ``page(ws)`` drives it from this thread.

    ``overrides``: more scenario settings (default: none, and then the page has no learning layer)."""
    urls: queue.Queue[str] = queue.Queue()
    trace = tmp_path / "view.jsonl"
    scenario = load_scenario("continuous-leaky", {"scenario.duration": duration, **(overrides or {})})
    results = []
    options = RunOptions(handle_sigint=False, record=str(trace), view=True, on_view=urls.put)
    thread = threading.Thread(target=lambda: results.append(run_scenario(scenario, options)), daemon=True)
    thread.start()
    with connect(urls.get(timeout=WAIT).replace("http", "ws") + "ws", open_timeout=WAIT) as ws:
        hello = json.loads(ws.recv(timeout=WAIT))
        assert hello["type"] == "hello" and hello["clock"] == "virtual" and hello["regions"]
        assert (hello["learning"] is None) == (overrides is None)  # the schemas learn only when told to
        page(ws, thread)
    thread.join(WAIT)
    assert not thread.is_alive()
    return trace.read_bytes(), results[0].summary


def frames_until(ws, condition) -> dict:
    """Read (and ack) messages until one satisfies ``condition``; return it."""
    while True:
        message = json.loads(ws.recv(timeout=WAIT))
        if message["type"] == "frame":
            try:
                ws.send('{"cmd": "ack"}')
            except ConnectionClosed:  # the run ended meanwhile: what it sent before closing is still to read
                pass
        if condition(message):
            return message


def reference(tmp_path, duration=DURATION) -> tuple[bytes, dict]:
    path = tmp_path / "reference.jsonl"
    scenario = load_scenario("continuous-leaky", {"scenario.duration": duration})
    result = run_scenario(scenario, RunOptions(handle_sigint=False, record=str(path)))
    return path.read_bytes(), result.summary


def results(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if k not in ("wall_seconds", "cpu_seconds", "speed", "view_pages")}


def test_a_paused_stepped_and_paced_run_is_the_same_run(tmp_path):
    def page(ws, run):
        ws.send('{"cmd": "pause"}')
        held = frames_until(ws, lambda m: m["type"] == "frame" and m["tick"] == 0)
        assert held["state"]["paused"] and held["state"]["stopped"]
        assert len(held["regions"]) == 50 and held["selected"] == []
        for _ in range(4):
            ws.send('{"cmd": "step"}')
        frames_until(ws, lambda m: m["type"] == "frame" and m["tick"] == 4)
        ws.send('{"cmd": "pace", "speed": 25}')  # 25 simulated s per wall s: the rest in ~40 ms
        end = frames_until(ws, lambda m: m["type"] == "end")
        assert end == {"type": "end", "outcome": "completed", "sim_seconds": DURATION}

    trace, summary = run_with_page(tmp_path, page)
    expected_trace, expected = reference(tmp_path)
    assert trace == expected_trace
    assert results(summary) == results(expected)


def test_a_pause_after_running_free_holds_the_run_and_changes_nothing(tmp_path):
    # Long enough that the run, free, cannot reach its end before the pause arrives, even when
    # the machine is loaded and this thread is slow to answer (1 s was raced under load).
    duration = 10.0  # [s] simulated

    def page(ws, run):
        ws.send('{"cmd": "pace", "speed": 0}')
        frames_until(ws, lambda m: m["type"] == "frame" and m["tick"] >= 10)
        ws.send('{"cmd": "pause"}')
        # the frame the run stopped at: a frame made after the pause arrived but before the run
        # reached its hold says "paused" and not yet "stopped" (a step counts from the stop)
        held = frames_until(ws, lambda m: m["type"] == "frame" and m["state"]["stopped"])
        assert held["state"]["paused"]
        assert not held["state"]["ended"] and held["tick"] < 60 * duration - 1  # held, not run to the end
        ws.send('{"cmd": "step", "ticks": 2}')
        frames_until(ws, lambda m: m["type"] == "frame" and m["tick"] == held["tick"] + 2)
        ws.send('{"cmd": "pace", "speed": 0}')
        frames_until(ws, lambda m: m["type"] == "end")

    trace, summary = run_with_page(tmp_path, page, duration)
    expected_trace, expected = reference(tmp_path, duration)
    assert trace == expected_trace and results(summary) == results(expected)


def test_a_page_that_never_acks_is_sent_one_frame_and_the_run_goes_on(tmp_path):
    def page(ws, run):
        ws.send('{"cmd": "pace", "speed": 0}')  # as fast as possible, and never read or ack again
        run.join(WAIT)  # connected to the end: the run closes the connection

    trace, summary = run_with_page(tmp_path, page)
    (stalled,) = summary["view_pages"]
    assert stalled["sent"] <= 2 and stalled["dropped"] > 0
    assert trace == reference(tmp_path)[0]


# -- the learning layer ------------------------------------------------------------------------


def learning_by_hand(events: list[dict], tick: int) -> tuple[dict, dict]:
    """Per (modality, region): the samples and the recent error after the trace's ``learning.sample``
    messages up to ``tick`` — √(Σ λ^(n−i) e_i² / Σ λ^(n−i)), λ = RECENT_ERROR_DECAY, as docs/view.md says."""
    from view.state import RECENT_ERROR_DECAY

    errors: dict[tuple[str, int], list[float]] = {}
    samples: dict[tuple[str, int], int] = {}
    for e in events:
        p = e["payload"]
        if p["tick"] <= tick:
            errors.setdefault((p["modality"], p["region"]), []).append(p["error"])
            samples[(p["modality"], p["region"])] = p["samples"]
    recent = {}
    for key, es in errors.items():
        weights = [RECENT_ERROR_DECAY ** (len(es) - 1 - i) for i in range(len(es))]
        recent[key] = (sum(w * e * e for w, e in zip(weights, es, strict=True)) / sum(weights)) ** 0.5
    return samples, recent


def assert_learning_as_in_trace(learning: dict, events: list[dict], tick: int, modalities: list[str]) -> None:
    samples, recent = learning_by_hand(events, tick)
    assert learning["modalities"] == modalities
    for i, modality in enumerate(modalities):
        for region in range(50):
            assert learning["samples"][i][region] == samples.get((modality, region), 0), (tick, modality, region)
            error = learning["error"][i][region]
            if (modality, region) in recent:
                assert error == pytest.approx(recent[(modality, region)], abs=1e-5), (tick, modality, region)
            else:
                assert error is None


def test_a_learning_runs_frames_carry_each_schemas_samples_and_recent_error_as_its_trace_says(tmp_path):
    duration = 20.0  # [s] simulated: scratch mode's explorer gives a few actions, each 3 samples
    frames: list[dict] = []

    def kept(message: dict) -> bool:
        if message["type"] == "frame":
            frames.append(message)
        return message["type"] == "end"

    def page(ws, run):
        ws.send('{"cmd": "pace", "speed": 0}')
        frames_until(ws, kept)

    trace, summary = run_with_page(tmp_path, page, duration, overrides={"learning.mode": "scratch"})
    events = [json.loads(line) for line in trace.decode().splitlines()]
    samples = [e for e in events if e["topic"] == "learning.sample"]
    assert len(samples) == summary["learning_samples"] > 10
    assert all(int(e["t"] * 60) == e["payload"]["tick"] for e in samples)  # at the tick it names (its half-tick)
    modalities = list(modality_names())
    assert frames[-1]["tick"] == 60 * duration - 1 and frames[-1]["learning"] is not None
    later = [f for f in frames if f["learning"] is not None]
    first = min(e["payload"]["tick"] for e in samples)
    assert later and all(f["learning"] is None for f in frames if f["tick"] < first)
    for frame in later[:: max(1, len(later) // 20)] + [frames[-1]]:
        assert_learning_as_in_trace(frame["learning"], samples, frame["tick"], modalities)

    # the replay of the recording: the same, at any tick it is scrubbed to
    path = tmp_path / "view.jsonl"
    episode = read_trace(path)
    assert ReplayView(episode).hello(None)["learning"] == {"mode": "scratch", "min_samples": 10, "decay": 0.8}
    ticks = sorted({e["payload"]["tick"] for e in samples})
    for tick in (ticks[0] - 1, ticks[0], ticks[len(ticks) // 2], episode.ticks - 1):
        frame = episode.frame_json(tick)
        if tick < ticks[0]:
            assert all(c == 0 for counts in frame["learning"]["samples"] for c in counts)
        assert_learning_as_in_trace(frame["learning"], samples, tick, modalities)


def test_a_sample_recorded_before_samples_carried_their_error_counts_and_leaves_the_error_as_it_was():
    from actors.region_grid import DEFAULT_GRID
    from view.state import Episode
    from world import WorldParams

    episode = Episode(WorldParams(), DEFAULT_GRID)
    old = {"modality": "prey", "region": 3, "samples": 1, "action": 1}
    episode.feed({"topic": "learning.sample", "payload": {**old, "tick": 10}})
    episode.feed({"topic": "learning.sample", "payload": {**old, "tick": 20, "samples": 2, "error": 0.5}})
    episode.feed({"topic": "learning.sample", "payload": {**old, "tick": 30, "samples": 3}})
    prey = episode.learning.modalities.index("prey")
    states = [episode.learning.frame_json(tick) for tick in (10, 20, 30)]
    assert [(f["samples"][prey][3], f["error"][prey][3]) for f in states] == [(1, None), (2, 0.5), (3, 0.5)]


def test_a_recording_without_learning_has_no_learning_layer(tmp_path):
    path = tmp_path / "offline.jsonl"
    scenario = load_scenario("continuous-leaky", {"scenario.duration": 1.0})
    run_scenario(scenario, RunOptions(handle_sigint=False, record=str(path)))
    episode = read_trace(path)
    assert ReplayView(episode).hello(None)["learning"] is None
    assert episode.frame_json(episode.ticks - 1)["learning"] is None


# -- connections that never become a page ------------------------------------------------------

SCHEMABOT = [sys.executable, "-m", "runtime.cli"]


def idle_connections(url: str, count: int) -> list[socket.socket]:
    """``count`` TCP connections to the view's port that say nothing, and one unfinished GET."""
    port = int(url.split(":")[2].split("/")[0])
    sockets = [socket.create_connection(("127.0.0.1", port), timeout=WAIT) for _ in range(count)]
    slow = socket.create_connection(("127.0.0.1", port), timeout=WAIT)
    slow.sendall(b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\n")  # and never the blank line
    return [*sockets, slow]


def closed_by_the_server(s: socket.socket) -> bool:
    s.settimeout(WAIT)
    try:
        return s.recv(1) == b""
    except ConnectionResetError:
        return True
    finally:
        s.close()


def test_idle_and_unfinished_connections_do_not_keep_a_live_run_from_ending_and_printing_its_json(tmp_path):
    process = subprocess.Popen(
        [*SCHEMABOT, "run", "random", "--duration", "1", "--view", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        url = process.stderr.readline().split()[2]
        held = idle_connections(url, 40)  # more than the server keeps: the rest are closed at once
        with connect(url.replace("http", "ws") + "ws", open_timeout=WAIT) as ws:
            ws.recv(timeout=WAIT)
            ws.send('{"cmd": "pace", "speed": 0}')
            frames_until(ws, lambda m: m["type"] == "end")
        out, _ = process.communicate(timeout=WAIT)  # on main: never, while a connection is idle
        assert process.returncode == 0 and json.loads(out)["outcome"] == "completed"
        assert all(closed_by_the_server(s) for s in held)
    finally:
        process.kill()
        process.wait()


def test_a_connection_that_never_asks_is_closed_after_the_request_time(tmp_path, monkeypatch):
    import view.server as server

    monkeypatch.setattr(server, "REQUEST_SECONDS", 0.2)

    def page(ws, run):
        (idle,) = idle_connections(ws.request.headers["Host"].join(["http://", "/x/"]), 0)
        assert closed_by_the_server(idle)  # while the run is still held
        assert run.is_alive()
        ws.send('{"cmd": "pace", "speed": 0}')
        frames_until(ws, lambda m: m["type"] == "end")

    run_with_page(tmp_path, page)


def test_the_replay_server_stops_at_once_on_ctrl_c_with_an_idle_connection_open(tmp_path):
    trace = tmp_path / "run.jsonl"
    scenario = load_scenario("random", {"scenario.duration": 1.0})
    run_scenario(scenario, RunOptions(handle_sigint=False, record=str(trace)))
    process = subprocess.Popen([*SCHEMABOT, "view", str(trace)], stderr=subprocess.PIPE, text=True)
    try:
        url = process.stderr.readline().split()[2]
        held = idle_connections(url, 3)
        with urllib.request.urlopen(url, timeout=WAIT) as response:  # the page is served meanwhile
            assert response.status == 200
        process.send_signal(signal.SIGINT)
        started = time.monotonic()
        assert process.wait(WAIT) == 0
        assert time.monotonic() - started < STOP_SECONDS  # on main: ~20 s, blocked on the idle sockets
        for s in held:
            s.close()
    finally:
        process.kill()
        process.wait()
