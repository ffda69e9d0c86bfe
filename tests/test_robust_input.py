"""Bad input of every kind gets one line and exit status 2, promptly, in bounded memory.

Each defect of issue 20's "Bad input" list has a test here; the property-based tests
(hypothesis, bounded by the profile in conftest.py) mutate scenario files, ``--set`` values and
model files and hold the contract: one line ``schemabot <cmd>: error: ...`` and exit 2, or a
valid run; never a traceback, never a hang.  Commands run in-process (``runtime.cli.main``)
with tiny durations.
"""

from __future__ import annotations

import json
import os
import stat
import sys

import pytest
from hypothesis import given
from hypothesis import strategies as st

from learning.model_file import content_hash
from learning.model_lookup import bundled_model_path
from runtime.cli import main
from runtime.errors import InputError, one_line
from scenarios import __file__ as _scenarios_init

SCENARIOS = os.path.dirname(_scenarios_init)


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, command: str = "run") -> None:
    assert code == 2, err
    lines = err.strip("\n").split("\n")
    assert len(lines) == 1, err
    assert lines[0].startswith(f"schemabot {command}: error: "), err
    assert "Traceback" not in err
    assert lines[0].isprintable()
    assert len(lines[0]) <= 500


def assert_one_line_or_valid(code: int, err: str, command: str = "run") -> None:
    if code == 0:
        assert "Traceback" not in err
        return
    assert_one_line_error(code, err, command)


# -- the error line itself -------------------------------------------------------------------


def test_an_input_error_escapes_control_characters_and_is_cut_to_a_sane_length():
    error = InputError("file a\nb\x1b[31m: bad " + "x" * 10_000)
    text = str(error)
    assert "\n" not in text and "\x1b" not in text
    assert "a\\nb\\x1b[31m" in text
    assert len(text) <= 400 and text.endswith("...")
    assert one_line("ok") == "ok"


def test_a_file_name_with_a_newline_and_a_bad_key_is_one_escaped_line(capsys, tmp_path):
    path = tmp_path / "two\nlines\x1b[2J.toml"
    path.write_text('[controller]\nkind = "random"\n[world]\nno_such_key = 1\n')
    code, _, err = run_cli(capsys, "run", str(path), "--duration", "0.1")
    assert_one_line_error(code, err)
    assert "\\x1b" in err and "unknown key 'no_such_key'" in err


def test_a_megabyte_value_is_not_echoed_in_full(capsys):
    code, _, err = run_cli(
        capsys, "run", "random", "--duration", "0.1", "--set", 'world.robot_mass="' + "x" * (1 << 20) + '"'
    )
    assert_one_line_error(code, err)


# -- numbers ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "assignment",
    [
        "world.robot_mass=" + "1" * 400,  # OverflowError in float() before
        "world.predator_count=9223372036854775808",  # the world failed, then the summary raised AttributeError
        "scenario.seed=" + "9" * 400,
        "world.robot_mass=" + "9" * 5000,  # tomllib's ValueError (the integer-string conversion limit)
        "world.walls=" + "[" * 3000,  # RecursionError
    ],
)
def test_numbers_too_big_or_nested_too_deep_are_one_line(capsys, assignment):
    code, _, err = run_cli(capsys, "run", "random", "--duration", "0.1", "--set", assignment)
    assert_one_line_error(code, err)


@pytest.mark.parametrize(
    "text",
    [
        "[scenario]\nseed = " + "9" * 5000 + "\n",
        "x = " + "[" * 3000 + "\n",
        "[scenario]\nduration = " + "1" * 400 + "\n",
    ],
)
def test_a_scenario_file_with_a_huge_number_or_deep_nesting_is_one_line(capsys, tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code, _, err = run_cli(capsys, "run", str(path), "--duration", "0.1")
    assert_one_line_error(code, err)


# -- what the world cannot run ----------------------------------------------------------------


@pytest.mark.parametrize(
    "assignment, words",
    [
        ("world.robot_mass=1e-300", "top speed"),
        ("world.robot_max_force=1e308", "robot_max_force"),
        ("world.region_half_size=1e308", "region_half_size"),
        ("world.robot_radius=5", "robot_radius"),
        ("world.wall_radius=50", "wall_radius"),
        ("world.prey_count=20000", "prey_count"),  # 3.8 GB then SIGSEGV before
        ("world.physics_substeps=100000000", "physics_substeps"),  # hung before
        ("world.physics_iterations=1000000000", "physics_iterations"),  # hung before
    ],
)
def test_values_the_world_cannot_run_are_refused_at_validation_with_the_reason(capsys, assignment, words):
    code, _, err = run_cli(capsys, "run", "random", "--duration", "0.1", "--set", assignment)
    assert_one_line_error(code, err)
    assert words in err
    assert "ours:" in err  # the bound says why it is there


def test_a_world_that_cannot_be_laid_out_is_an_input_error_not_an_actor_failure(capsys):
    # Each value valid alone; together the walls cover the robot's start disc.
    code, _, err = run_cli(
        capsys,
        "run",
        "random",
        "--duration",
        "0.1",
        "--set",
        "world.walls=[[-3.0, 0.0, 3.0, 0.0], [0.0, -3.0, 0.0, 3.0]]",
        "--set",
        "world.wall_radius=1.0",
        "--set",
        "world.robot_start_radius=0.5",
    )
    assert_one_line_error(code, err)
    assert "cannot be laid out" in err and "failed" not in err


# -- files -----------------------------------------------------------------------------------


def test_a_fifo_or_a_device_as_model_file_is_refused_without_reading(capsys, tmp_path):
    fifo = tmp_path / "model.json"
    os.mkfifo(fifo)
    for path in (str(fifo), "/dev/zero"):
        code, _, err = run_cli(
            capsys, "run", "continuous-leaky", "--duration", "0.1", "--set", f'controller.model="{path}"'
        )
        assert_one_line_error(code, err)
        assert "not a regular file" in err


def test_a_fifo_as_scenario_file_is_refused_without_reading(capsys, tmp_path):
    fifo = tmp_path / "scenario.toml"
    os.mkfifo(fifo)
    code, _, err = run_cli(capsys, "run", str(fifo), "--duration", "0.1")
    assert_one_line_error(code, err)


def test_an_oversized_scenario_file_is_refused_by_its_size(capsys, tmp_path):
    path = tmp_path / "big.toml"
    with open(path, "wb") as stream:
        stream.truncate(2 << 20)  # sparse: 2 MiB of zeros, no time to write
    code, _, err = run_cli(capsys, "run", str(path), "--duration", "0.1")
    assert_one_line_error(code, err)
    assert "bytes" in err


@pytest.mark.parametrize("text", ["", "[scenario]\nseed = 3\n", '[scenario]\ndescription = "cut'])
def test_an_empty_or_truncated_scenario_never_runs_the_random_controller_silently(capsys, tmp_path, text):
    path = tmp_path / "cut.toml"
    path.write_text(text)
    code, _, err = run_cli(capsys, "run", str(path), "--duration", "0.1")
    assert_one_line_error(code, err)


def test_a_truncated_continuous_leaky_file_that_lost_its_controller_is_refused(capsys, tmp_path):
    text = open(os.path.join(SCENARIOS, "continuous-leaky.toml")).read()
    cut = text[: text.index("[controller]")]
    path = tmp_path / "cut.toml"
    path.write_text(cut)
    code, _, err = run_cli(capsys, "run", str(path), "--duration", "0.1")
    assert_one_line_error(code, err)
    assert "[controller] kind is not set" in err


def test_duration_on_the_command_line_does_not_hide_an_invalid_duration_in_the_file(capsys, tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[scenario]\nduration = -5.0\n[controller]\nkind = "random"\n')
    code, _, err = run_cli(capsys, "run", str(path), "--duration", "0.1")
    assert_one_line_error(code, err)
    assert "duration" in err


@pytest.mark.parametrize("flag", ["--record", "--log"])
def test_an_unwritable_destination_is_refused_before_the_run(capsys, tmp_path, flag):
    missing = tmp_path / "missing" / "out.jsonl"
    code, _, err = run_cli(capsys, "run", "random", "--duration", "0.1", flag, str(missing))
    assert_one_line_error(code, err)
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(stat.S_IRUSR | stat.S_IXUSR)
        code, _, err = run_cli(capsys, "run", "random", "--duration", "0.1", flag, str(locked / "out"))
        assert_one_line_error(code, err)


def test_a_read_only_filesystem_destination_is_refused_before_the_run(capsys):
    if not os.path.isdir("/proc/self"):
        pytest.skip("no /proc")
    code, _, err = run_cli(capsys, "run", "random", "--duration", "0.1", "--record", "/proc/self/trace.jsonl")
    assert_one_line_error(code, err)


def test_a_busy_trace_port_is_one_line(capsys):
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        code, _, err = run_cli(capsys, "run", "random", "--duration", "0.1", "--trace-port", str(port))
    assert_one_line_error(code, err)
    assert str(port) in err


def test_a_long_tmpdir_puts_the_socket_in_a_short_private_directory(tmp_path, monkeypatch):
    import asyncio
    import tempfile

    from runtime.live import TraceServer
    from runtime.trace import Tracer

    deep = tmp_path / ("d" * 60) / ("e" * 60)
    deep.mkdir(parents=True)
    monkeypatch.setenv("TMPDIR", str(deep))
    monkeypatch.setattr(tempfile, "tempdir", None)

    async def start_and_close():
        server = TraceServer(Tracer())
        endpoint = await server.start()
        try:
            assert len(os.fsencode(endpoint)) <= 100
            assert stat.S_IMODE(os.stat(os.path.dirname(endpoint)).st_mode) == 0o700
        finally:
            await server.close({})
        return endpoint

    endpoint = asyncio.run(start_and_close())
    assert not os.path.exists(endpoint) and not os.path.exists(os.path.dirname(endpoint))


# -- model files -------------------------------------------------------------------------------


def _model_document() -> dict:
    with open(bundled_model_path("n25"), encoding="utf-8") as stream:
        return json.load(stream)


def _write_model(tmp_path, document: dict, rehash: bool = True, name: str = "m.json") -> str:
    if rehash:
        document["sha256"] = content_hash(document)
    path = tmp_path / name
    path.write_text(json.dumps(document))
    return str(path)


def test_weights_as_400_digit_integers_are_one_line(capsys, tmp_path):
    document = _model_document()
    document["models"]["prey"][0][0][0] = 10**400
    path = tmp_path / "m.json"
    # content_hash cannot encode it either way; the weight check comes first
    path.write_text(json.dumps(document))
    code, _, err = run_cli(capsys, "models", str(path))
    assert_one_line_error(code, err, "models")


def test_weights_of_1e308_are_refused_before_they_overflow_the_fused_reward(capsys, tmp_path):
    document = _model_document()
    document["models"]["obstacles"][3][1][2] = 1e308
    path = _write_model(tmp_path, document)
    code, _, err = run_cli(
        capsys, "run", "continuous-leaky", "--duration", "0.1", "--set", f'controller.model="{path}"'
    )
    assert_one_line_error(code, err)
    assert "models.obstacles[3][1][2]" in err


@pytest.mark.parametrize(
    "quality", [{"prey": {}}, {"prey": 3}, {"prey": {"n_samples": "x"}}, {"prey": {"n_samples": 1}}]
)
def test_a_malformed_quality_block_with_a_valid_hash_is_one_line(capsys, tmp_path, quality):
    document = _model_document()
    document["quality"] = quality
    code, _, err = run_cli(capsys, "models", _write_model(tmp_path, document))
    assert_one_line_error(code, err, "models")


def test_created_by_with_terminal_escapes_is_printed_escaped(capsys, tmp_path):
    document = _model_document()
    document["created_by"] = "evil \x1b]0;pwned\x07\x1b[2J"
    code, out, err = run_cli(capsys, "models", _write_model(tmp_path, document))
    assert code == 0, err
    assert "\x1b" not in out and "\x07" not in out
    assert "\\x1b]0;pwned" in out


# -- properties ------------------------------------------------------------------------------

_BUNDLED_TEXT = open(os.path.join(SCENARIOS, "random.toml"), encoding="utf-8").read()


@st.composite
def mutated_scenarios(draw) -> str:
    text = _BUNDLED_TEXT
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["cut", "insert", "replace_number", "delete"]))
        at = draw(st.integers(0, max(0, len(text) - 1)))
        if kind == "cut":
            text = text[:at]
        elif kind == "insert":
            text = (
                text[:at]
                + draw(
                    st.sampled_from(
                        [
                            "[",
                            "]",
                            "=",
                            "\n",
                            '"',
                            "9" * 400,
                            "-1",
                            "1e308",
                            "nan",
                            "[world]\n",
                            "x = 1\n",
                            "\x00",
                            "\x1b[31m",
                        ]
                    )
                )
                + text[at:]
            )
        elif kind == "delete":
            end = at + draw(st.integers(1, 50))
            text = text[:at] + text[end:]
        else:
            number = draw(
                st.one_of(
                    st.integers(-(10**30), 10**30).map(str),
                    st.floats(allow_nan=False, allow_infinity=False).map(repr),
                    st.sampled_from(["inf", "-inf", "nan", "0", "1e-300"]),
                )
            )
            digits = [i for i, c in enumerate(text) if c.isdigit()]
            if digits:
                i = digits[at % len(digits)]
                text = text[:i] + number + text[i + 1 :]
    return text


@given(text=mutated_scenarios())
def test_property_a_mutated_scenario_file_is_one_line_and_exit_2_or_a_valid_run(capsys, tmp_path, text):
    path = tmp_path / "mutated.toml"
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    code, _, err = run_cli(capsys, "run", str(path), "--duration", "0.05")
    assert_one_line_or_valid(code, err)


_KEYS = [
    "world.prey_count",
    "world.predator_count",
    "world.robot_mass",
    "world.robot_radius",
    "world.wall_radius",
    "world.region_half_size",
    "world.robot_max_force",
    "world.physics_substeps",
    "world.ray_count",
    "world.walls",
    "world.noise_fraction",
    "scenario.seed",
    "scenario.duration",
    "supervision.max_restarts",
    "controller.kind",
    "controller.tau_leak",
    "reward.obstacles",
    "reward.prey_length",
    "nosuch.key",
    "world",
]
_VALUES = st.one_of(
    st.integers(-(2**70), 2**70).map(str),
    st.floats().map(repr),
    st.sampled_from(
        [
            "9" * 400,
            "[" * 500,
            '"random"',
            '"x"',
            "true",
            "[]",
            "[[0,0,0,0]]",
            "{}",
            "nan",
            "inf",
            "1e308",
            "-0.0",
            "",
            "=",
            "\x1b[2J",
        ]
    ),
    st.text(max_size=20),
)


@given(key=st.sampled_from(_KEYS), value=_VALUES)
def test_property_any_set_is_one_line_and_exit_2_or_a_valid_run(capsys, key, value):
    code, _, err = run_cli(capsys, "run", "random", "--duration", "0.05", "--set", f"{key}={value}")
    assert_one_line_or_valid(code, err)


@st.composite
def mutated_models(draw):
    document = _model_document()
    where = draw(st.sampled_from(["weight", "rank", "quality", "created_by", "world", "seed", "top"]))
    value = draw(
        st.one_of(
            st.integers(-(10**500), 10**500),
            st.floats(),
            st.text(max_size=10),
            st.none(),
            st.lists(st.integers(), max_size=3),
            st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
        )
    )
    if where == "weight":
        modality = draw(st.sampled_from(["obstacles", "prey", "predator"]))
        document["models"][modality][draw(st.integers(0, 49))][draw(st.integers(0, 3))][draw(st.integers(0, 6))] = value
    elif where == "rank":
        document["ranks"]["prey"][draw(st.integers(0, 49))] = value
    elif where == "quality":
        document["quality"] = draw(st.one_of(st.none(), st.just({"prey": value}), st.just(value)))
    elif where == "created_by":
        document["created_by"] = value
    elif where == "world":
        document["world"]["prey_count"] = value
    elif where == "seed":
        document["seed"] = value
    else:
        document[draw(st.sampled_from(["format", "version", "models", "ranks"]))] = value
    rehash = draw(st.booleans())
    return document, rehash


@given(mutated=mutated_models())
def test_property_a_mutated_model_file_is_one_line_and_exit_2_or_valid(capsys, tmp_path, mutated):
    document, rehash = mutated
    path = tmp_path / "m.json"
    try:
        if rehash:
            document["sha256"] = content_hash(document)
    except (ValueError, TypeError):
        pass  # not hashable as canonical JSON (a NaN, a huge int): written as it is
    sys.set_int_max_str_digits(0)  # json.dumps of a 500-digit int
    try:
        path.write_text(json.dumps(document))
    finally:
        sys.set_int_max_str_digits(4300)
    code, _, err = run_cli(capsys, "models", str(path))
    assert_one_line_or_valid(code, err, "models")


_SPEC_TEXT = open(os.path.join(SCENARIOS, "experiments", "leak-tau.toml"), encoding="utf-8").read()


@given(
    text=st.builds(
        lambda cut, insert, at: (_SPEC_TEXT[:cut] + insert + _SPEC_TEXT[cut:])[: max(at, cut)],
        st.integers(0, len(_SPEC_TEXT)),
        st.sampled_from(
            [
                "",
                "[",
                "]]",
                "=",
                "\n",
                '"',
                "9" * 400,
                "9" * 5000,
                "-1",
                "1e308",
                "nan",
                "[[condition]]\n",
                "[" * 3000,
                "x = 1\n",
                "seeds = 0\n",
                "\x1b[2J",
            ]
        ),
        st.integers(0, len(_SPEC_TEXT) + 50),
    )
)
def test_property_a_mutated_experiment_spec_is_an_input_error_or_plans(tmp_path, text):
    from lab.experiment import plan_episodes
    from lab.spec import load_experiment

    path = tmp_path / "spec.toml"
    path.write_text(text, encoding="utf-8")
    try:
        plan_episodes(load_experiment(str(path)))
    except InputError as exc:
        assert "\n" not in str(exc) and len(str(exc)) <= 400


def test_a_megabyte_created_by_is_shown_cut_saying_how_long_it_is(capsys, tmp_path):
    document = _model_document()
    document["created_by"] = "schemabot train " + "x" * (1 << 20)
    code, out, err = run_cli(capsys, "models", _write_model(tmp_path, document))
    assert code == 0, err
    line = next(line for line in out.splitlines() if line.startswith("  created by: "))
    assert len(line) < 400 and line.endswith(f"... ({len(document['created_by'])} characters in all)")
    assert max(len(line) for line in out.splitlines()) < 400
