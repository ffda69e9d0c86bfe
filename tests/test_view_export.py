"""`schemabot export`: a recording as an MCAP file, read back with the mcap reader: the same
messages, topics, times and sequence numbers as the trace, each valid under its channel's schema."""

from __future__ import annotations

import json

import jsonschema
import pytest
from mcap.reader import make_reader

from runtime import RunOptions, load_scenario, run_scenario
from runtime.cli import main

DURATION = 3.0  # [s] simulated


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    """A gzip recording of continuous-leaky with a crash (the supervisor's topic too)."""
    path = tmp_path_factory.mktemp("export") / "run.jsonl.gz"
    overrides = {"scenario.duration": DURATION, "faults.crash": ["schema.prey.7@1", "motor@2"]}
    result = run_scenario(
        load_scenario("continuous-leaky", overrides), RunOptions(handle_sigint=False, record=str(path))
    )
    assert result.outcome == "completed" and result.summary["restarts"] == 2
    return path


def exported(capsys, recording, out) -> str:
    assert main(["export", str(recording), "--out", str(out)]) == 0
    return capsys.readouterr().err


def test_an_exported_recording_reads_back_with_the_traces_messages_topics_and_times(capsys, recording, tmp_path):
    from runtime.trace import trace_lines

    out = tmp_path / "run.mcap"
    told = exported(capsys, recording, out)
    lines = [line.rstrip("\n") for _, line in trace_lines(recording)]
    events = [json.loads(line) for line in lines]
    assert told == f"export: wrote {out} ({len(lines)} messages on {len({e['topic'] for e in events})} topics)\n"
    with open(out, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(events)
        assert {c.topic for c in summary.channels.values()} == {e["topic"] for e in events}
        assert len(summary.channels) == len({e["topic"] for e in events})  # one channel per topic
        read = list(reader.iter_messages(log_time_order=False))  # in the order written: the trace's
    assert len(read) == len(events)
    for (schema, channel, message), line, event in zip(read, lines, events, strict=True):
        assert channel.topic == event["topic"] and channel.message_encoding == "json"
        assert message.log_time == message.publish_time == round(event["t"] * 1e9)  # simulated time, ns
        assert message.sequence == event["seq"]
        assert message.data.decode() == line  # the line itself: nothing lost
        assert schema.encoding == "jsonschema"
    assert {e["topic"] for e in events} >= {"runtime.run", "runtime.supervisor", "raw.obstacles", "motor.action"}


def test_every_exported_message_is_valid_under_its_channels_schema(capsys, recording, tmp_path):
    out = tmp_path / "run.mcap"
    exported(capsys, recording, out)
    with open(out, "rb") as stream:
        reader = make_reader(stream)
        validators = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.id not in validators:
                document = json.loads(schema.data)
                jsonschema.Draft202012Validator.check_schema(document)
                validators[channel.id] = jsonschema.Draft202012Validator(document)
            validators[channel.id].validate(json.loads(message.data))
    supervisor = next(json.loads(s.data) for s in reader.get_summary().schemas.values() if s.name == "ActorRestarted")
    assert supervisor["properties"]["payload"]["required"] == ["actor", "restarts", "error", "handling"]


def test_the_schema_of_a_message_is_derived_from_its_class_so_a_wrong_payload_is_refused():
    from actors.messages import RawCreatures
    from runtime.messages import message_schema

    schema = message_schema(RawCreatures)
    good = {"tick": 3, "robot": [0.0, 1.0, 0.5], "creatures": [[1.0, 2.0, 0.0, 0.0]]}
    jsonschema.validate(good, schema)
    for bad in ({**good, "tick": 3.5}, {**good, "robot": [0.0, 1.0]}, {k: v for k, v in good.items() if k != "tick"}):
        with pytest.raises(jsonschema.ValidationError):
            jsonschema.validate(bad, schema)


def test_equal_recordings_export_to_equal_bytes(capsys, recording, tmp_path):
    first, second = tmp_path / "a.mcap", tmp_path / "b.mcap"
    exported(capsys, recording, first)
    exported(capsys, recording, second)
    assert first.read_bytes() == second.read_bytes()
    assert oct(first.stat().st_mode & 0o777) == "0o600"  # as private as the recording


@pytest.mark.parametrize("case", ["/dev/zero", "damaged", "not mcap", "unwritable", "not a trace"])
def test_bad_input_to_export_is_one_line_exit_2_and_writes_nothing(capsys, recording, tmp_path, case):
    out = tmp_path / "out.mcap"
    source = str(recording)
    if case == "/dev/zero":
        source = "/dev/zero"
    elif case == "damaged":
        data = bytearray(recording.read_bytes())
        data[len(data) // 2 : len(data) // 2 + 20] = bytes(20)
        (tmp_path / "damaged.jsonl.gz").write_bytes(bytes(data))
        source = str(tmp_path / "damaged.jsonl.gz")
    elif case == "not mcap":
        out = tmp_path / "out.json"
    elif case == "unwritable":
        out = tmp_path / "missing" / "out.mcap"
    else:
        (tmp_path / "list.jsonl").write_text("[1, 2, 3]\n")
        source = str(tmp_path / "list.jsonl")
    before = set(tmp_path.rglob("*"))
    try:
        code = main(["export", source, "--out", str(out)])
    except SystemExit as exit_:
        code = int(exit_.code)
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and err.startswith("schemabot export: error: "), err
    assert set(tmp_path.rglob("*")) == before
