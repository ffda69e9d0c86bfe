"""The view in a real browser (Debian's chromium, headless, driven by Selenium).

The tests read what the page draws — canvas pixels, the status line's tick, the action log —
and compare it with the run's recorded trace.  A page never changes a run: its trace and its
figures are those of the same run without a page.  In CI (``CI=true``) a missing browser
fails these tests instead of skipping them.

Waits are Selenium's explicit waits on a condition of the page (never a fixed sleep).  Set
``SCHEMABOT_VIEW_SCREENSHOTS=DIR`` to save the live and replay pages as PNGs (docs/media).
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import threading
import urllib.error
import urllib.request

import pytest

from actors.region_grid import DEFAULT_GRID
from runtime import RunOptions, load_scenario, run_scenario
from view.frame import COLOURS, hex_rgb
from view.state import read_trace

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
DURATION = 3.0  # [s] simulated: a short run
WAIT = 30.0  # [s] wall: the longest a condition of the page may take (a backstop, not a pace)
HOTTEST = (253, 231, 37)  # the heatmap's colour for the best region (view.js HEAT[-1])
CANVAS = 560  # [px] the world canvas
VIEW_MARGIN = 0.5  # [m] as frame.py


def _browser_missing() -> str | None:
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    for path in (CHROMIUM, CHROMEDRIVER):
        if not os.path.exists(path):
            return f"{path} is missing (apt-get install chromium chromium-driver)"
    return None


@pytest.fixture(scope="module")
def browser():
    missing = _browser_missing()
    if missing:
        if os.environ.get("CI") == "true":
            pytest.fail(f"the browser tests need a browser in CI: {missing}")
        pytest.skip(missing)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-dev-shm-usage",
        "--disable-gpu",
        "--window-size=1060,900",
        "--force-device-scale-factor=1",
    ):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(WAIT)
    yield driver
    driver.quit()


def wait_until(driver, condition, what: str):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, WAIT, poll_frequency=0.05).until(lambda d: condition(d), message=what)


def status(driver) -> dict[str, str]:
    return driver.execute_script("return Object.assign({}, document.getElementById('status').dataset)")


def pixel(driver, canvas: str, x: float, y: float) -> tuple[int, int, int]:
    rgba = driver.execute_script(
        "const c = document.getElementById(arguments[0]);"
        "return Array.from(c.getContext('2d').getImageData(arguments[1], arguments[2], 1, 1).data);",
        canvas,
        int(x),
        int(y),
    )
    return tuple(rgba[:3])


def world_pixel(half_size: float, x: float, y: float) -> tuple[float, float]:
    half = half_size + VIEW_MARGIN
    return (x + half) / (2 * half) * CANVAS, (half - y) / (2 * half) * CANVAS


def screenshot(driver, name: str) -> None:
    folder = os.environ.get("SCHEMABOT_VIEW_SCREENSHOTS")
    if folder:
        driver.save_screenshot(os.path.join(folder, name))


class LiveRun:
    """``run_scenario(..., view=True)`` in a thread (its own looptime loop); ``url`` once listening."""

    def __init__(self, tmp_path, name: str, duration: float = DURATION) -> None:
        self.trace = tmp_path / f"{name}.jsonl"
        self.urls: queue.Queue[str] = queue.Queue()
        # The region values recorded too, so that the test can compare the page's heatmap
        # (which reads the blackboard) with the trace.
        scenario = load_scenario(
            "continuous-leaky", {"scenario.duration": duration, "controller.publish_region_values": True}
        )
        options = RunOptions(handle_sigint=False, record=str(self.trace), view=True, on_view=self.urls.put)
        self.result = None
        self.thread = threading.Thread(target=self._run, args=(scenario, options), daemon=True)
        self.thread.start()
        self.url = self.urls.get(timeout=WAIT)

    def _run(self, scenario, options) -> None:
        self.result = run_scenario(scenario, options)

    def join(self):
        self.thread.join(WAIT)
        assert not self.thread.is_alive(), "the run did not end"
        return self.result


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The same run without a view (region values recorded, as in LiveRun): trace and figures."""
    path = tmp_path_factory.mktemp("reference") / "reference.jsonl"
    scenario = load_scenario(
        "continuous-leaky", {"scenario.duration": DURATION, "controller.publish_region_values": True}
    )
    result = run_scenario(scenario, RunOptions(handle_sigint=False, record=str(path)))
    return path.read_bytes(), figures(result.summary), path


def figures(summary: dict) -> dict:
    """The run's results: everything but how long it took and who watched."""
    return {k: v for k, v in summary.items() if k not in ("wall_seconds", "cpu_seconds", "speed", "view_pages")}


def last_action(trace) -> dict:
    events = [json.loads(line) for line in trace.read_text().splitlines()]
    return [e["payload"] for e in events if e["topic"] == "motor.action" and e["payload"]["kind"] != "idle"][-1]


def test_the_live_page_draws_the_robot_the_best_region_and_the_last_action_of_the_trace(browser, tmp_path, reference):
    run = LiveRun(tmp_path, "live")
    browser.get(run.url + "?pace=max")
    wait_until(browser, lambda d: status(d).get("ended") == "1", "the page shows the end of the run")
    result = run.join()
    screenshot(browser, "view-live.png")
    tick = int(status(browser)["tick"])
    episode = read_trace(run.trace)
    assert tick == episode.ticks - 1  # the last frame of the run
    # the world: the robot's colour where the trace puts the robot
    x, y, _ = episode.poses[tick - episode.first]
    assert pixel(browser, "world", *world_pixel(episode.params.region_half_size, x, y)) == hex_rgb(COLOURS["robot"])
    # the competition: the hottest cell is the best region of the trace at that tick
    values = episode.region_values[tick - episode.first]
    best = max(range(DEFAULT_GRID.n_regions), key=lambda r: values[r])
    column, row = best % 10, 4 - best // 10  # p2 across, p1 up
    cell = [
        pixel(browser, "heatmap", (column + fx) * 40, (row + fy) * 40)
        for fx, fy in ((0.2, 0.5), (0.5, 0.8), (0.8, 0.3))
    ]
    assert cell.count(HOTTEST) >= 2, cell
    # the action log: its latest entry is the trace's last action event
    latest = browser.find_element("css selector", "#log tbody tr.latest")
    expected = last_action(run.trace)
    assert (
        latest.get_attribute("data-kind"),
        int(latest.get_attribute("data-action")),
        int(latest.get_attribute("data-region")),
    ) == (expected["kind"], expected["action"], expected["region"])
    # and the page changed nothing
    trace, reference_figures, _ = reference
    assert run.trace.read_bytes() == trace
    assert figures(result.summary) == reference_figures
    (page,) = result.summary["view_pages"]
    assert page["sent"] >= 1


def test_two_pages_pause_step_and_release_one_run_and_see_the_same_tick(browser, tmp_path, reference):
    run = LiveRun(tmp_path, "two")
    browser.get(run.url + "?paused=1")
    first = browser.current_window_handle
    wait_until(browser, lambda d: status(d).get("tick") == "0", "page 1 shows tick 0, held")
    browser.switch_to.new_window("tab")
    browser.get(run.url + "?paused=1")
    second = browser.current_window_handle
    wait_until(browser, lambda d: status(d).get("tick") == "0", "page 2 shows tick 0")
    for _ in range(3):
        browser.find_element("id", "step").click()
    wait_until(browser, lambda d: status(d).get("tick") == "3", "page 2 stepped to tick 3")
    browser.switch_to.window(first)
    wait_until(browser, lambda d: status(d).get("tick") == "3", "page 1 follows the same run to tick 3")
    browser.find_element("id", "speed").send_keys("max")
    browser.find_element("id", "play").click()
    wait_until(browser, lambda d: status(d).get("ended") == "1", "page 1 sees the end")
    browser.switch_to.window(second)
    wait_until(browser, lambda d: status(d).get("ended") == "1", "page 2 sees the end")
    assert status(browser)["tick"] == str(round(DURATION * 60) - 1)
    browser.close()
    browser.switch_to.window(first)
    result = run.join()
    assert len(result.summary["view_pages"]) == 2
    assert run.trace.read_bytes() == reference[0] and figures(result.summary) == reference[1]


def test_a_page_closed_mid_run_changes_nothing(browser, tmp_path, reference):
    run = LiveRun(tmp_path, "closed")
    browser.switch_to.new_window("tab")
    browser.get(run.url + "?paused=1")
    for _ in range(5):
        browser.find_element("id", "step").click()
    wait_until(browser, lambda d: status(d).get("tick") == "5", "the page stepped to tick 5")
    browser.close()  # the run was held at tick 5; with no page left it goes on alone
    browser.switch_to.window(browser.window_handles[0])
    result = run.join()
    assert result.outcome == "completed"
    assert run.trace.read_bytes() == reference[0] and figures(result.summary) == reference[1]


def test_a_wrong_or_missing_token_gets_403_and_no_websocket(tmp_path):
    run = LiveRun(tmp_path, "token", duration=0.5)
    base = run.url.rsplit("/", 2)[0]  # http://127.0.0.1:PORT
    for url in (base + "/", base + "/not-the-token/", base + "/view.js", run.url[:-2] + "/"):
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(url, timeout=WAIT)
        assert refused.value.code == 403, url
    from websockets.exceptions import ConnectionClosed, InvalidStatus
    from websockets.sync.client import connect

    with pytest.raises(InvalidStatus) as refused_ws:
        connect(base.replace("http", "ws") + "/not-the-token/ws", open_timeout=WAIT)
    assert refused_ws.value.response.status_code == 403
    with urllib.request.urlopen(run.url, timeout=WAIT) as page:  # the right token: the page
        assert page.status == 200 and b"view.js" in page.read()
    with connect(run.url.replace("http", "ws") + "ws", open_timeout=WAIT) as ws:  # release the run
        assert json.loads(ws.recv(timeout=WAIT))["type"] == "hello"
        ws.send(json.dumps({"cmd": "pace", "speed": 0}))
        while json.loads(ws.recv(timeout=WAIT))["type"] != "end":
            try:
                ws.send('{"cmd": "ack"}')
            except ConnectionClosed:  # the run ended meanwhile: what it sent before closing is still to read
                pass
    assert run.join().outcome == "completed"


@pytest.fixture()
def replay(reference):
    """``schemabot view TRACE`` as a process; yields its URL, stopped with Ctrl-C (SIGINT)."""
    process = subprocess.Popen(
        [sys.executable, "-m", "runtime.cli", "view", str(reference[2])], stderr=subprocess.PIPE, text=True
    )
    line = process.stderr.readline()
    assert line.startswith("view: open http://127.0.0.1:"), line
    yield line.split()[2]
    process.send_signal(signal.SIGINT)
    assert process.wait(WAIT) == 0


def test_the_replay_page_scrubs_to_a_time_and_jumps_to_the_next_action_start(browser, replay, reference):
    episode = read_trace(reference[2])
    browser.get(replay)
    wait_until(browser, lambda d: status(d).get("tick") == "0", "the replay shows tick 0")
    target = 50  # scrub to t = 50/60 s (between two bursts of actions)
    browser.execute_script(
        "const t = document.getElementById('timeline'); t.value = arguments[0];t.dispatchEvent(new Event('input'));",
        target,
    )
    wait_until(browser, lambda d: status(d).get("tick") == str(target), "the replay shows the scrubbed tick")
    x, y, _ = episode.poses[target]
    assert pixel(browser, "world", *world_pixel(episode.params.region_half_size, x, y)) == hex_rgb(COLOURS["robot"])
    starts = [m.tick for m in episode.moments if m.kind == "action" and m.tick > target]
    assert starts, "the reference run has an action start after the scrubbed tick"
    browser.find_element("id", "moment-kind").send_keys("action starts")
    browser.find_element("id", "next").click()
    wait_until(browser, lambda d: status(d).get("tick") == str(starts[0]), "next lands on the next action start")
    latest = browser.find_element("css selector", "#log tbody tr.latest")
    assert int(latest.get_attribute("data-tick")) == starts[0]
    assert latest.get_attribute("data-kind") in ("started", "replaced")
    screenshot(browser, "view-replay.png")
    browser.find_element("id", "prev").click()
    previous = [m.tick for m in episode.moments if m.kind == "action" and m.tick < starts[0]]
    wait_until(browser, lambda d: status(d).get("tick") == str(previous[-1]), "prev goes back one action start")


def test_the_ci_script_installs_the_browser():
    text = open(os.path.join(os.path.dirname(__file__), "..", ".ci", "run"), encoding="utf-8").read()
    assert "chromium-driver" in text and shutil.which("bash")
