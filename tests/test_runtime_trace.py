"""The trace: recorded JSON lines are byte-identical for identical runs, and differ with the seed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest
from toy_system import TOY

from runtime import RunOptions, capture_trace, register_system, run_scenario, scenario_from_table, unregister_system


@pytest.fixture(autouse=True)
def toy_registered():
    register_system(TOY)
    yield
    unregister_system("toy")


def toy_scenario(seed: int = 1, duration: float = 2.0, **toy):
    table = {"scenario": {"system": "toy", "seed": seed, "duration": duration}, "toy": toy}
    return scenario_from_table(table, name="toy", source="toy.toml")


def test_two_recordings_of_the_same_run_are_byte_identical_and_another_seed_differs(tmp_path):
    paths = [tmp_path / "a.jsonl", tmp_path / "b.jsonl", tmp_path / "c.jsonl"]
    for path, seed in zip(paths, (7, 7, 8), strict=True):
        result = run_scenario(toy_scenario(seed), RunOptions(record=str(path)))
        assert result.outcome == "completed"
    a, b, c = (p.read_bytes() for p in paths)
    assert a == b
    assert a != c
    lines = a.decode().splitlines()
    assert len(lines) == 1 + 120 + 14  # the header, source0 at 60 Hz and source1 at 7 Hz for 2 s
    header = json.loads(lines[0])
    assert (header["seq"], header["topic"], header["type"]) == (0, "runtime.run", "RunInfo")
    assert header["payload"]["seed"] == 7 and header["payload"]["table"]["scenario"]["system"] == "toy"
    first = json.loads(lines[1])
    assert set(first) == {"t", "seq", "topic", "sender", "type", "payload"}
    assert first["t"] == 0.0 and first["seq"] == 1 and first["type"] == "Sample"
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".partial")]


def test_recordings_are_identical_across_processes_with_different_hash_seeds(tmp_path):
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {os.path.dirname(__file__)!r})
        from toy_system import TOY
        from runtime import RunOptions, register_system, run_scenario, scenario_from_table
        register_system(TOY)
        table = {{"scenario": {{"system": "toy", "seed": 5, "duration": 1.0}}, "toy": {{}}}}
        run_scenario(scenario_from_table(table, name="toy", source="toy.toml"), RunOptions(record=sys.argv[1]))
    """)
    outputs = []
    for hash_seed in ("0", "12345"):
        out = tmp_path / f"trace-{hash_seed}.jsonl"
        env = {**os.environ, "PYTHONHASHSEED": hash_seed}
        subprocess.run([sys.executable, "-c", script, str(out)], check=True, env=env)
        outputs.append(out.read_bytes())
    assert outputs[0] == outputs[1] and outputs[0]


def test_capture_trace_yields_the_filtered_messages_of_runs_inside_the_block():
    with capture_trace(["toy.source1"]) as events:
        run_scenario(toy_scenario(duration=1.0))
    assert [e["payload"]["tick"] for e in events] == list(range(7))
    assert {e["topic"] for e in events} == {"toy.source1"}
    assert [e["t"] for e in events] == [round(k / 7, 6) for k in range(7)]


def test_a_failed_recording_leaves_no_file_behind(tmp_path):
    target = tmp_path / "trace.jsonl"

    def explode(endpoint: str) -> None:
        raise RuntimeError("stopped after the recording was opened")

    with pytest.raises(RuntimeError):
        run_scenario(toy_scenario(), RunOptions(record=str(target), trace=True, on_endpoint=explode))
    assert os.listdir(tmp_path) == []


def test_the_trace_json_equals_the_canonical_json_of_the_payload_view():
    """The fast encoder path gives byte-for-byte what encoding payload_of's view gives."""
    import dataclasses
    import json

    import numpy as np

    from runtime import Envelope, message, payload_of
    from runtime.trace import TraceEvent

    @message
    class Inner:
        values: tuple

    @message
    class Outer:
        name: str
        inner: Inner
        items: tuple
        mapping: dict
        scalar: float

    msg = Outer("x", Inner((1.5, 2, -0.0)), (Inner((3.25,)), (np.float64(0.1), 7)), {"a": [1, 2]}, np.float64(2.5))
    event = TraceEvent(Envelope("topic.a", "sender", 0.25, 3, msg))
    fields = {"t": 0.25, "seq": 3, "topic": "topic.a", "sender": "sender", "type": "Outer", "payload": payload_of(msg)}
    assert event.json == json.dumps(fields, sort_keys=True, separators=(",", ":"), allow_nan=False)
    assert dataclasses.is_dataclass(msg)
