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
import math
import os
import queue
import shutil
import signal
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

import pytest

from actors.region_grid import DEFAULT_GRID
from runtime import RunOptions, load_scenario, run_scenario
from view.frame import COLOURS, hex_rgb, offscreen_markers
from view.state import read_trace

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
DURATION = 3.0  # [s] simulated: a short run
WAIT = 30.0  # [s] wall: the longest a condition of the page may take (a backstop, not a pace)
HOTTEST = (253, 231, 37)  # the heatmap's colour for the best region (view.js HEAT[-1])
CANVAS = 560  # [px] the world canvas
VIEW_MARGIN = 0.5  # [m] as frame.py
PACED_SECONDS = 10.0  # [s] wall: how long the default pace is watched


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
    os.environ.setdefault("SE_AVOID_STATS", "true")  # Selenium Manager sends no usage statistics
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-dev-shm-usage",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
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


def test_the_live_page_at_its_default_pace_runs_the_run_at_one_simulated_second_per_second(browser, tmp_path):
    # The page as a user opens it: no ?pace=, so the speed menu's default (1x real time).
    run = LiveRun(tmp_path, "default-pace", duration=PACED_SECONDS + 6.0)
    browser.get(run.url)
    wait_until(browser, lambda d: int(status(d).get("tick", -1)) >= 30, "the run starts at the page's pace")
    start_tick, start = int(status(browser)["tick"]), time.monotonic()
    target = start_tick + round(PACED_SECONDS * 60)
    wait_until(browser, lambda d: int(status(d)["tick"]) >= target, f"the run reaches tick {target}")
    ticks, seconds = int(status(browser)["tick"]) - start_tick, time.monotonic() - start
    pace = ticks / 60 / seconds  # simulated s per wall s
    assert 0.8 <= pace <= 1.2, f"{ticks} ticks in {seconds:.2f} s of wall time: {pace:.2f}x, expected 1x"
    browser.find_element("id", "speed").send_keys("max")  # the rest as fast as it goes
    wait_until(browser, lambda d: status(d).get("ended") == "1", "the page sees the end")
    assert run.join().outcome == "completed"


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


# -- the camera, the layers, the colour scale, the plots' axes; a default recording's heatmap ------

OUTSIDE_SECONDS = 50.0  # [s] simulated: long enough for some seed's robot to leave the region


def record_a_run_leaving_the_region(path, beyond: float) -> None:
    """Record continuous-leaky (a default recording) at the first seed whose robot goes ``beyond``
    [m] past the region's edge within OUTSIDE_SECONDS: found, not pinned, since which seeds wander
    depends on the world and the bundled model."""
    for seed in range(1, 21):
        scenario = load_scenario("continuous-leaky", {"scenario.duration": OUTSIDE_SECONDS, "scenario.seed": seed})
        run_scenario(scenario, RunOptions(handle_sigint=False, record=str(path)))
        episode = read_trace(path)
        half = episode.params.region_half_size
        if any(max(abs(v) for v in pose[:2]) > half + beyond for pose in episode.poses):
            return
    raise AssertionError(f"no robot of seeds 1-20 goes {beyond} m past the region within {OUTSIDE_SECONDS} s")


@pytest.fixture(scope="module")
def wanderer(tmp_path_factory):
    """A default recording (no publish_region_values) of a run whose robot leaves the region."""
    path = tmp_path_factory.mktemp("wanderer") / "run.jsonl.gz"
    record_a_run_leaving_the_region(path, VIEW_MARGIN + 1)
    return path


@pytest.fixture()
def wanderer_replay(wanderer):
    process = subprocess.Popen(
        [sys.executable, "-m", "runtime.cli", "view", str(wanderer)], stderr=subprocess.PIPE, text=True
    )
    line = process.stderr.readline()
    assert line.startswith("view: open http://127.0.0.1:"), line
    yield line.split()[2]
    process.send_signal(signal.SIGINT)
    assert process.wait(WAIT) == 0


def seek(driver, tick: int) -> None:
    driver.execute_script(
        "const t = document.getElementById('timeline'); t.value = arguments[0]; t.dispatchEvent(new Event('input'));",
        tick,
    )
    wait_until(driver, lambda d: status(d).get("tick") == str(tick), f"the replay shows tick {tick}")


def drawn_at(driver, x: float, y: float) -> tuple[int, int, int]:
    """The world canvas's pixel where world point (x, y) [m] lands in the view it shows now."""
    cx, cy, hx, hy = (
        float(v) for v in driver.execute_script("return document.getElementById('world').dataset.view").split(",")
    )
    return pixel(driver, "world", (x - cx + hx) / (2 * hx) * CANVAS, (cy + hy - y) / (2 * hy) * CANVAS)


def world_data(driver) -> dict[str, str]:
    return driver.execute_script("return Object.assign({}, document.getElementById('world').dataset)")


def test_the_replay_keeps_the_robot_in_the_picture_and_marks_what_is_off_screen(browser, wanderer_replay, wanderer):
    """Before: at t = 300 s of the default run the page showed walls and prey, no robot, no hint where."""
    episode = read_trace(wanderer)
    half = episode.params.region_half_size
    far = next(k for k in range(episode.ticks) if max(abs(v) for v in episode.poses[k][:2]) > half + VIEW_MARGIN + 1)
    x, y, _ = episode.poses[far]
    browser.get(wanderer_replay)
    wait_until(browser, lambda d: status(d).get("tick") == "0", "the replay shows tick 0")
    seek(browser, far)
    robot = hex_rgb(COLOURS["robot"])
    assert world_data(browser)["camera"] == "fit" and world_data(browser)["offscreen"] in ("", "predator")
    assert drawn_at(browser, x, y) == robot  # fit: the region and the robot, however far it went
    browser.find_element("id", "camera-region").click()
    wait_until(browser, lambda d: "robot" in world_data(d)["offscreen"].split(","), "the region view marks the robot")
    marker = next(
        m for m in offscreen_markers(episode.frame_state(far, camera="region"), (CANVAS, CANVAS)) if m[0] == "robot"
    )
    assert drawn_at(browser, marker[1], marker[2]) == robot  # the marker at the edge, towards the robot
    browser.find_element("id", "camera-follow").click()
    wait_until(browser, lambda d: world_data(d)["camera"] == "follow", "follow")
    assert pixel(browser, "world", CANVAS / 2, CANVAS / 2) == robot  # centred on the robot
    half_before = float(world_data(browser)["view"].split(",")[2])
    browser.find_element("id", "zoom-in").click()
    wait_until(browser, lambda d: float(world_data(d)["view"].split(",")[2]) < half_before, "zoomed in")
    assert float(world_data(browser)["view"].split(",")[2]) == pytest.approx(half_before / 1.25, rel=1e-3)
    assert pixel(browser, "world", CANVAS / 2, CANVAS / 2) == robot


def test_the_layers_can_be_hidden_one_by_one(browser, wanderer_replay, wanderer):
    episode = read_trace(wanderer)
    browser.get(wanderer_replay + "?camera=region")
    wait_until(browser, lambda d: status(d).get("tick") == "0", "the replay shows tick 0")
    seek(browser, 30)
    px, py = episode.predators[30][0]
    assert drawn_at(browser, px, py) == hex_rgb(COLOURS["predator"])
    browser.find_element("id", "layer-creatures").click()
    wait_until(browser, lambda d: drawn_at(d, px, py) != hex_rgb(COLOURS["predator"]), "the creatures hidden")
    assert drawn_at(browser, px, py) == hex_rgb(COLOURS["background"])
    browser.find_element("id", "layer-heatmap").click()
    wait_until(browser, lambda d: not d.find_element("id", "heatmap").is_displayed(), "the heatmap hidden")
    for layer in ("rays", "trail"):
        assert browser.find_element("id", f"layer-{layer}").is_selected()
    assert not browser.find_element("id", "layer-learning").is_displayed()  # its schemas do not learn


def test_a_default_recordings_replay_shows_the_competition_with_its_colour_scale(browser, wanderer_replay, wanderer):
    """Before: grey unless the run was recorded with --set controller.publish_region_values=true."""
    episode = read_trace(wanderer)
    tick = 120
    browser.get(wanderer_replay)
    wait_until(browser, lambda d: status(d).get("tick") == "0", "the replay shows tick 0")
    seek(browser, tick)
    values = episode.region_values[tick - episode.first]
    known = [r for r in range(DEFAULT_GRID.n_regions) if not math.isnan(values[r])]
    best = max(known, key=lambda r: values[r])
    column, row = best % 10, 4 - best // 10
    cell = [
        pixel(browser, "heatmap", (column + fx) * 40, (row + fy) * 40)
        for fx, fy in ((0.2, 0.5), (0.5, 0.8), (0.8, 0.3))
    ]
    assert cell.count(HOTTEST) >= 2, cell
    scale = browser.execute_script("return Object.assign({}, document.getElementById('heat-scale').dataset)")
    assert float(scale["lo"]) == pytest.approx(min(values[r] for r in known), abs=1e-5)  # frames round to 1e-5
    assert float(scale["hi"]) == pytest.approx(max(values[r] for r in known), abs=1e-5)
    assert pixel(browser, "heat-scale", 399, 3) == HOTTEST  # the scale ends on the best region's colour


def test_the_reward_plots_have_a_time_axis_and_their_titles_do_not_overlap_the_curves(browser, wanderer_replay):
    browser.get(wanderer_replay)
    wait_until(browser, lambda d: status(d).get("tick") == "0", "the replay shows tick 0")
    seek(browser, 600)
    plot = browser.execute_script("return Object.assign({}, document.getElementById('rewards').dataset)")
    ticks = [float(t) for t in plot["ticks"].split(",")]
    assert ticks[0] == 0 and ticks[-1] <= OUTSIDE_SECONDS and len(ticks) >= 3  # seconds, round steps
    assert float(plot["t1"]) == pytest.approx(OUTSIDE_SECONDS - 0.1, abs=0.2)
    strip = browser.execute_script(
        "const c = document.getElementById('rewards');"
        "return Array.from(c.getContext('2d').getImageData(0, 0, c.width, 12).data);"
    )
    curve = (0x22, 0x22, 0x22)  # the accumulated reward's colour: never in its title's strip
    assert not any(tuple(strip[i : i + 3]) == curve for i in range(0, len(strip), 4))


# -- the learning layer ---------------------------------------------------------------------------

LEARNING_SECONDS = 8.0  # [s] simulated: the scratch explorer's first actions give samples


@pytest.fixture(scope="module")
def learner(tmp_path_factory):
    """A short recording of a run whose schemas learn from scratch."""
    path = tmp_path_factory.mktemp("learner") / "run.jsonl"
    scenario = load_scenario("continuous-leaky", {"scenario.duration": LEARNING_SECONDS, "learning.mode": "scratch"})
    run_scenario(scenario, RunOptions(handle_sigint=False, record=str(path)))
    return path


def test_a_learning_recordings_replay_draws_each_regions_samples_and_errors_and_hides_them(browser, learner):
    episode = read_trace(learner)
    last = episode.ticks - 1
    learning = episode.frame_json(last)["learning"]
    counts = [min(samples[r] for samples in learning["samples"]) for r in range(DEFAULT_GRID.n_regions)]
    assert sum(counts) > 0, "the recording has samples"
    command = [sys.executable, "-m", "runtime.cli", "view", str(learner)]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    try:
        line = process.stderr.readline()
        assert line.startswith("view: open http://127.0.0.1:"), line
        browser.get(line.split()[2])
        wait_until(browser, lambda d: status(d).get("tick") == "0", "the replay shows tick 0")
        assert browser.find_element("id", "layer-learning").is_selected()
        seek(browser, last)
        data = browser.execute_script("return Object.assign({}, document.getElementById('heatmap').dataset)")
        assert data["samples"] == ",".join(str(c) for c in counts)
        # the prey's worst region: its bar is full height (20 px of the 40 px cell), in the prey's colour
        i = learning["modalities"].index("prey")
        errors = learning["error"][i]
        worst = max((r for r in range(DEFAULT_GRID.n_regions) if errors[r] is not None), key=lambda r: errors[r])
        assert float(data["errorScales"].split(",")[i]) == pytest.approx(errors[worst])
        column, row = worst % 10, 4 - worst // 10
        bar = ((column * 40 + 3 + (i + 0.5) * (40 - 6) / 3), row * 40 + 40 - 3 - 10)
        assert pixel(browser, "heatmap", *bar) == hex_rgb(COLOURS["prey"])
        screenshot(browser, "view-learning.png")
        browser.find_element("id", "layer-learning").click()
        wait_until(browser, lambda d: not d.find_element("id", "learning-note").is_displayed(), "the layer hidden")
        assert pixel(browser, "heatmap", *bar) != hex_rgb(COLOURS["prey"])
    finally:
        process.send_signal(signal.SIGINT)
        assert process.wait(WAIT) == 0
