"""Processes and signals of `schemabot experiment` and `schemabot run`: nothing orphaned, Ctrl-C
always works, the resume hint works verbatim, the output folder is checked before anything runs.

These tests start real commands and wait for real processes (bounded waits that poll, never a
fixed sleep): what they check is what the kernel does with processes and signals.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from lab.episodes import EPISODES_FILE, read_episodes
from runtime.cli import main

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc; PR_SET_PDEATHSIG")

SCHEMABOT = [sys.executable, "-m", "runtime.cli"]
POLL = 0.05  # [s] wall: how often a bounded wait looks again
# The spec's own seeds and duration are not the ones run: a resume that forgot --seeds or
# --duration would run other episodes (or be refused), and the test would see it.
SPEC = """
[experiment]
seeds = 12
duration = 20.0
[[condition]]
name = "random"
scenario = "random"
"""


def wait_until(
    condition: Callable[[], object], timeout: float, what: str, show: Callable[[], object] | None = None
) -> object:
    """Poll ``condition`` until it is true (returned) or ``timeout`` wall seconds pass (fail,
    with what ``show`` returns then)."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"not within {timeout} s: {what}" + (f"; {show()}" if show else ""))
        time.sleep(POLL)


def session_processes(session: int) -> dict[int, str]:
    """pid -> command line of the live (not zombie) processes of a session, from /proc."""
    found = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            command = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:  # gone meanwhile
            continue
        state, _ppid, _group, sid = stat[stat.rindex(")") + 2 :].split()[:4]
        if int(sid) == session and state != "Z":
            found[int(entry)] = command
    return found


def kill_session(session: int) -> None:
    """Clean-up after a failed test: what the test started, by its session id."""
    for pid in session_processes(session):
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def wait_session_gone(child: subprocess.Popen, what: str) -> None:
    """Wait (bounded) until no live process of ``child``'s session is left."""
    wait_until(
        lambda: not session_processes(child.pid),
        timeout=30,
        what=what,
        show=lambda: f"left: {session_processes(child.pid)}",
    )


def end_session(child: subprocess.Popen) -> None:
    """Clean-up after a test, passed or failed: ``child`` and whatever is left of its session."""
    if child.poll() is None:
        child.kill()
        child.wait()
    kill_session(child.pid)


@pytest.fixture
def spec(tmp_path) -> Path:
    path = tmp_path / "many.toml"
    path.write_text(SPEC, encoding="utf-8")
    return path


@linux_only
@pytest.mark.parametrize("engine", ["local", "dask"])
def test_sigkill_of_an_experiment_leaves_no_worker_nor_resource_tracker_behind(spec, tmp_path, engine):
    """Before: 2 pool workers and multiprocessing's resource tracker lived on for minutes.
    (A Dask LocalCluster's workers watch their nanny's process themselves.)"""
    out = tmp_path / "out"
    command = [*SCHEMABOT, "experiment", str(spec), "--out", str(out), "--workers", "2", "--engine", engine]
    with open(tmp_path / "stderr", "wb") as stderr:
        child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)
    try:
        workers = wait_until(
            lambda: [p for p, c in session_processes(child.pid).items() if "spawn_main" in c][1:],
            timeout=60,
            what="two pool workers started",
        )
        assert workers
        assert any("resource_tracker" in c for c in session_processes(child.pid).values())
        child.kill()
        child.wait(timeout=10)
        wait_session_gone(child, "every child gone")
    finally:
        end_session(child)


@linux_only
def test_without_prctl_a_watching_thread_ends_the_process_with_its_parent(tmp_path):
    """The fallback where prctl is absent: a grandchild told it is not on Linux watches its
    parent, and ends when the parent is killed outright."""
    grandchild = (
        "import os, sys, threading; sys.platform = 'other'; "
        "from runtime.signals import die_with_parent; "
        "print(os.getpid(), die_with_parent(os.getppid()), flush=True); threading.Event().wait()"
    )
    middle = f"import subprocess, sys; subprocess.Popen([sys.executable, '-c', {grandchild!r}]); input()"
    child = subprocess.Popen(
        [sys.executable, "-c", middle], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, start_new_session=True
    )
    try:
        pid, how = child.stdout.readline().split()
        assert how == "watch"
        assert int(pid) in session_processes(child.pid)
        child.kill()
        child.wait(timeout=10)
        wait_until(lambda: not session_processes(child.pid), timeout=10, what="the watching grandchild gone")
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        kill_session(child.pid)


def test_die_with_parent_uses_the_kernel_on_linux():
    if not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux's")
    code = "import os; from runtime.signals import die_with_parent; print(die_with_parent(os.getppid()))"
    result = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.stdout.strip() == "prctl", result.stderr


def start_experiment(spec: Path, out: Path, *extra: str, sigint_ignored: bool) -> subprocess.Popen:
    """`schemabot experiment` in a subprocess, SIGINT inherited as ignored (a script's
    background job, `cmd &`) or as a terminal's job has it."""
    disposition = signal.SIG_IGN if sigint_ignored else signal.SIG_DFL
    return subprocess.Popen(
        [*SCHEMABOT, "experiment", str(spec), "--out", str(out), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        preexec_fn=lambda: signal.signal(signal.SIGINT, disposition),
        start_new_session=True,
    )


def interrupt_after_first_progress(child: subprocess.Popen, name: str) -> tuple[int, str]:
    """SIGINT once the progress says an episode finished; (exit status, the rest of stderr)."""
    try:
        for line in child.stderr:
            if line.startswith(f"{name}: ") and not line.startswith(f"{name}: 0/"):
                child.send_signal(signal.SIGINT)
                break
        rest = child.stderr.read()
        return child.wait(timeout=60), rest
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        kill_session(child.pid)


def test_ctrl_c_stops_an_experiment_that_inherited_sigint_ignored(spec, tmp_path):
    """Before: SIGINT did nothing, the experiment ran all its episodes."""
    child = start_experiment(spec, tmp_path / "out", "--workers", "1", sigint_ignored=True)
    code, rest = interrupt_after_first_progress(child, "many")
    assert code == 130, rest
    assert "schemabot experiment: interrupted;" in rest and "--resume" in rest
    assert len(read_episodes(tmp_path / "out" / EPISODES_FILE).episodes) < 12


def test_ctrl_c_stops_a_run_that_inherited_sigint_ignored(tmp_path):
    """`schemabot run` handles SIGINT on its event loop; SIGINT inherited ignored changes nothing."""
    child = subprocess.Popen(
        [*SCHEMABOT, "run", "random", "--realtime", "--duration", "60", "--json", "--trace-port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
        start_new_session=True,
    )
    try:
        wait_until(lambda: "live trace:" in child.stderr.readline(), timeout=60, what="the run started")
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 130, err
    summary = json.loads(out)
    assert summary["outcome"] == "interrupted"
    assert summary["sim_seconds"] < 60


def test_the_resume_hint_works_verbatim_and_keeps_the_finished_episodes(spec, tmp_path):
    """Before: the hint dropped --seeds and --duration, so it was refused ("use another --out")."""
    out = tmp_path / "out"
    options = ("--seeds", "6", "--duration", "3", "--workers", "1")
    code, rest = interrupt_after_first_progress(start_experiment(spec, out, *options, sigint_ignored=False), "many")
    assert code == 130, rest
    hint = re.search(r"continue with: (.*)$", rest, re.MULTILINE)
    assert hint, rest
    command = hint.group(1)
    assert shlex.split(command)[:2] == ["schemabot", "experiment"] and command.count("--resume") == 1
    before = read_episodes(out / EPISODES_FILE).episodes
    assert 1 <= len(before) < 6

    bin_folder = str(Path(sys.executable).parent)  # where `schemabot` is installed
    resumed = subprocess.run(
        command,
        shell=True,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PATH": bin_folder + os.pathsep + os.environ.get("PATH", "")},
    )
    assert resumed.returncode == 0, resumed.stderr
    after = read_episodes(out / EPISODES_FILE).episodes
    ids = [(e["condition"], e["seed"]) for e in after]
    assert sorted(ids) == [("random", seed) for seed in range(1, 7)]  # every seed once, no duplicate
    assert after[: len(before)] == before  # the finished ones kept as they were, not run again
    assert f"{len(before)} resumed" in resumed.stderr


def test_a_resume_with_other_options_says_which_and_how_to_continue(spec, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["experiment", str(spec), "--out", str(out), "--seeds", "1", "--duration", "2", "--workers", "1"]) == 0
    capsys.readouterr()
    before = (out / EPISODES_FILE).read_bytes()
    assert main(["experiment", str(spec), "--out", str(out), "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "its 1 finished episodes were run (the duration was 2.0 s, now 20.0 s)" in err
    assert "give --duration 2.0 with --resume to continue it (its episodes are kept)" in err
    assert "or choose another --out for the changed experiment" in err
    assert "use another --out" not in err
    assert (out / EPISODES_FILE).read_bytes() == before


@contextlib.contextmanager
def read_only(folder: Path) -> Iterator[None]:
    """``folder`` made unwritable for real: mode 0555, or for root (who ignores permission
    bits) the immutable attribute, which stops root too (skipped where chattr cannot set it)."""
    if os.geteuid() != 0:
        folder.chmod(0o555)
        try:
            yield
        finally:
            folder.chmod(0o755)
        return
    if shutil.which("chattr") is None or subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode:
        pytest.skip("root, and no immutable attribute here (chattr +i): nothing makes a folder read-only")
    try:
        yield
    finally:
        subprocess.run(["chattr", "-i", str(folder)], check=True)


@pytest.mark.parametrize(
    "where", ["read-only folder", "inside a read-only folder", "a file", "under a file", "a dangling link"]
)
def test_an_unwritable_out_is_one_line_exit_2_and_nothing_written(spec, tmp_path, capsys, where):
    """Before: a traceback (PermissionError, FileExistsError, NotADirectoryError), exit 1."""
    locked = tmp_path / "locked"
    locked.mkdir()
    blocker = tmp_path / "blocker"
    blocker.write_text("x", encoding="utf-8")
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "nowhere")
    out = {
        "read-only folder": locked,
        "inside a read-only folder": locked / "new" / "out",
        "a file": blocker,
        "under a file": blocker / "out",
        "a dangling link": dangling,
    }[where]
    listing = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))  # rglob lists the link too
    with read_only(locked) if "read-only" in where else contextlib.nullcontext():
        code = main(["experiment", str(spec), "--out", str(out), "--seeds", "1", "--duration", "1"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith(f"schemabot experiment: error: --out {out}: "), err
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == listing


def test_an_out_on_a_read_only_file_system_is_one_line_exit_2(spec, tmp_path):
    """A real read-only mount (a tmpfs mounted ro in a private mount namespace, `unshare -m`)."""
    mount = tmp_path / "mount"
    mount.mkdir()
    out = mount / "out"
    script = (
        f"mount -t tmpfs -o ro none {shlex.quote(str(mount))} && "
        f"exec {shlex.join([*SCHEMABOT, 'experiment', str(spec), '--out', str(out), '--seeds', '1'])}"
    )
    if (
        shutil.which("unshare") is None
        or subprocess.run(
            ["unshare", "-m", "sh", "-c", f"mount -t tmpfs -o ro none {shlex.quote(str(mount))}"], capture_output=True
        ).returncode
    ):
        pytest.skip("cannot mount a read-only file system here (unshare -m needs privileges)")
    result = subprocess.run(["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith(f"schemabot experiment: error: --out {out}: ") and result.stderr.count("\n") == 1
    assert "Read-only file system" in result.stderr or "not writable" in result.stderr


def start_recording(path: Path) -> subprocess.Popen:
    """A real-time run recording to ``path``, once its partial file exists (it is running)."""
    child = subprocess.Popen(
        [*SCHEMABOT, "run", "random", "--realtime", "--duration", "60", "--json", "--record", str(path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    wait_until(lambda: list(path.parent.glob(".trace-*.partial")), timeout=60, what="the recording started")
    return child


def test_a_recording_cut_by_sigkill_leaves_a_partial_file_that_the_next_recording_removes(tmp_path):
    child = start_recording(tmp_path / "killed.jsonl")
    try:
        child.kill()
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    (stale,) = tmp_path.glob(".trace-*.partial")
    assert stale.name.startswith(f".trace-{child.pid}-")
    result = subprocess.run(
        [*SCHEMABOT, "run", "random", "--duration", "1", "--record", str(tmp_path / "next.jsonl")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["next.jsonl"]


def test_a_recording_cut_by_ctrl_c_ends_with_a_line_saying_so(tmp_path):
    from runtime.trace import read_trace

    path = tmp_path / "cut.jsonl"
    child = start_recording(path)
    try:
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 130, err
    last = list(read_trace(path))[-1]
    assert (last["type"], last["payload"]["complete"]) == ("RunEnded", False)
    assert last["payload"]["sim_seconds"] == json.loads(out)["sim_seconds"] < 60
    assert not list(tmp_path.glob(".trace-*.partial"))


# -- schemabot train --shards: a stop, or a kill, ends every process of it -----------------------


@linux_only
@pytest.mark.parametrize(
    "signum, to_group", [(signal.SIGINT, True), (signal.SIGTERM, False), (signal.SIGKILL, False)], ids=str
)
def test_a_stopped_training_in_shards_leaves_no_process_and_says_how_to_resume(tmp_path, signum, to_group):
    """Before: SIGTERM exited 143 and left the workers running under PID 1, writing BrokenPipe
    tracebacks; a terminal's Ctrl-C (SIGINT to the whole process group) printed ~70 lines of
    tracebacks; SIGKILL left the workers and the resource tracker."""
    out = tmp_path / "m.json"
    command = [*SCHEMABOT, "train", "--shards", "2", "--workers", "2", "--samples-per-schema", "10", "--out", str(out)]
    with open(tmp_path / "stderr", "wb") as stderr:
        child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)
    try:
        wait_until(
            lambda: len([c for c in session_processes(child.pid).values() if "spawn_main" in c]) >= 2,
            timeout=60,
            what="two shard workers started",
        )
        wait_until(lambda: "samples kept" in (tmp_path / "stderr").read_text(), timeout=60, what="the shards run")
        if to_group:
            os.killpg(child.pid, signum)  # what a terminal's Ctrl-C does
        else:
            os.kill(child.pid, signum)
        code = child.wait(timeout=60)
        wait_session_gone(child, "every process of the training gone")
    finally:
        end_session(child)
    err = (tmp_path / "stderr").read_text()
    assert not out.exists()
    if signum == signal.SIGKILL:
        assert code == -signal.SIGKILL
        return
    assert code == 130, err
    assert "Traceback" not in err and "BrokenPipeError" not in err, err
    hint = err.strip().splitlines()[-1]
    assert hint.startswith("schemabot train: interrupted; ") and "continue with: schemabot train " in hint, err
    assert hint.endswith(" --workers 2 --resume") and "--shards 2" in hint, hint
