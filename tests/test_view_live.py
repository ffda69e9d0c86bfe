"""The live view's protocol without a browser: a page that pauses, steps and paces a run on the
virtual clock changes when each instant runs, never what happens in it."""

from __future__ import annotations

import json
import queue
import threading

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from runtime import RunOptions, load_scenario, run_scenario

DURATION = 1.0  # [s] simulated
WAIT = 30.0  # [s] wall: a backstop for a hung run, not a pace


def run_with_page(tmp_path, page, duration=DURATION) -> tuple[bytes, dict]:
    """Run continuous-leaky with --view in a thread; ``page(ws)`` drives it from this thread."""
    urls: queue.Queue[str] = queue.Queue()
    trace = tmp_path / "view.jsonl"
    scenario = load_scenario("continuous-leaky", {"scenario.duration": duration})
    results = []
    options = RunOptions(handle_sigint=False, record=str(trace), view=True, on_view=urls.put)
    thread = threading.Thread(target=lambda: results.append(run_scenario(scenario, options)), daemon=True)
    thread.start()
    with connect(urls.get(timeout=WAIT).replace("http", "ws") + "ws", open_timeout=WAIT) as ws:
        hello = json.loads(ws.recv(timeout=WAIT))
        assert hello["type"] == "hello" and hello["clock"] == "virtual" and hello["regions"]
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
        assert held["state"]["paused"] and len(held["regions"]) == 50 and held["selected"] == []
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
        held = frames_until(ws, lambda m: m["type"] == "frame" and m["state"]["paused"])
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
