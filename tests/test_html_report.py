"""report.html: self-contained, and its replay works in a real browser (headless Chromium)."""

import base64
import json
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from turtlescout import play
from turtlescout.cli import main
from turtlescout.descriptions import TURTLEBOT2
from turtlescout.msgs import OccupancyGrid
from turtlescout.outputs.html_report import DATA_MARKER, report_template
from turtlescout.outputs.replay_data import ReplayRecorder, grid_codes

CHROMIUM = Path("/usr/bin/chromium")
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--no-first-run", "--disable-sync"]
TIME_LIMIT = 30


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("html") / "run"
    assert main(["run", "--arena-seed", "0", "--time-limit", str(TIME_LIMIT), "--out", str(out),
                 "--quiet"]) == 0
    return out / "report.html"


def page_data(path: Path) -> dict:
    text = path.read_text()
    m = re.search(r'<script type="application/json" id="report-data">(.*?)</script>', text, re.S)
    return json.loads(m.group(1))


def test_report_is_one_self_contained_file(report):
    text = report.read_text()
    assert DATA_MARKER in report_template() and DATA_MARKER not in text
    assert report.stat().st_size < 5_000_000
    # Nothing to fetch: no src/href to anything but inline data, no @import or url().
    refs = re.findall(r'(?:src|href)\s*=\s*["\']([^"\']*)', text)
    assert all(r.startswith("data:") for r in refs), refs
    assert "@import" not in text and "url(" not in text and "fetch(" not in text
    data = page_data(report)
    replay = data["replay"]
    assert len(replay["t"]) >= TIME_LIMIT * 4  # 5 Hz captures
    assert replay["map"]["count"] and sum(replay["map"]["count"]) > 1000
    kinds = {e["kind"] for e in replay["events"]}
    assert {"status", "end"} <= kinds
    assert data["metrics"]["status"] == "completed"


def test_map_deltas_replay_to_the_final_map():
    recorder = ReplayRecorder()
    rec = play(2, time_limit_s=15.0, observers=[recorder]).record
    m = recorder.data.to_dict()["map"]
    (seg,) = m["segments"]
    dtype = np.uint16 if m["idxBytes"] == 2 else np.uint32
    idx = np.frombuffer(base64.b64decode(m["idx"]), dtype)
    codes = np.frombuffer(base64.b64decode(m["codes"]), np.uint8)
    assert len(idx) == len(codes) == sum(m["count"])
    state = np.zeros(seg["h"] * seg["w"], np.uint8)
    state[idx] = codes  # later updates overwrite earlier ones, as in the page
    grid = rec.final_map
    i0 = round((seg["oy"] - grid.origin_y) / grid.resolution)
    j0 = round((seg["ox"] - grid.origin_x) / grid.resolution)
    final = grid_codes(grid.data)[i0:i0 + seg["h"], j0:j0 + seg["w"]]
    assert np.array_equal(state.reshape(seg["h"], seg["w"]), final)
    assert (final > 0).sum() == (grid.data >= 0).sum()  # the crop holds every known cell


def test_a_restless_map_cannot_bloat_the_replay():
    recorder = ReplayRecorder()
    recorder.on_start(SimpleNamespace(time_limit_s=900.0, robot=TURTLEBOT2))
    truth = SimpleNamespace(x=0.0, y=0.0, yaw=0.0)
    rng = np.random.default_rng(0)
    for k in range(9000):  # a 100 x 100 map that changes half its cells at every step
        data = (100 * rng.integers(0, 2, (100, 100))).astype(np.int8)
        obs = SimpleNamespace(pose=None, scan=None,
                              map=OccupancyGrid(0.1 * k, 0.05, 0.0, 0.0, data))
        recorder.on_step(SimpleNamespace(time=0.1 * k, controller_status=None, truth=truth,
                                         observation=obs))
    assert recorder.map_period_s == 8.0
    assert sum(len(u.idx) for u in recorder.data.updates) < 2_000_000


def test_replay_in_headless_chromium(report, tmp_path):
    if not CHROMIUM.exists():
        pytest.skip("no browser: Debian chromium is not installed at /usr/bin/chromium "
                    "(apt-get install chromium); the HTML replay is not browser-tested")
    sync_api = pytest.importorskip("playwright.sync_api")
    url = report.resolve().as_uri()
    errors, requests = [], []
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 1000})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("request", lambda r: requests.append(r.url))
            page.goto(url, wait_until="load")
            assert errors == [] and requests == [url]
            now = lambda: float(page.locator("body").get_attribute("data-time"))  # noqa: E731
            assert now() == 0.0

            # Play advances the timeline; pause stops it.
            page.click("#play")
            page.wait_for_function("parseFloat(document.body.dataset.time) > 2", timeout=20_000)
            page.click("#play")
            paused = now()
            assert float(page.locator("#timeline").input_value()) == pytest.approx(paused, abs=0.1)

            # The map grows: more free cells at a later time.
            def canvas_at(t: float) -> tuple[str, int]:
                seek(page, t)
                url = page.evaluate("() => document.getElementById('replay').toDataURL()")
                return url, pixels_of(page, (0xf5, 0xf5, 0xf0))
            early, late = canvas_at(1.0), canvas_at(TIME_LIMIT - 2)
            assert early[0] != late[0]
            assert late[1] > early[1] > 0

            # Clicking an event jumps there.
            item = page.locator("#events li").nth(2)
            t_event = float(item.get_attribute("data-t"))
            assert t_event > 0
            item.click()
            assert now() == pytest.approx(t_event, abs=0.01)
            assert "current" in item.get_attribute("class")

            # Speed buttons switch, and the layer toggles redraw without errors.
            page.click("#speeds button[data-speed='30']")
            assert "on" in page.locator("#speeds button[data-speed='30']").get_attribute("class")
            page.click("#layer-scan")
            page.screenshot(path=str(tmp_path / "replay.png"), full_page=True)
            assert (tmp_path / "replay.png").stat().st_size > 10_000
            assert errors == [] and requests == [url]
        finally:
            browser.close()


def seek(page, t: float) -> None:
    """Move the replay's timeline to ``t`` seconds, as a user's drag does."""
    page.locator("#timeline").evaluate(
        "(el, v) => { el.value = v; el.dispatchEvent(new Event('input')); }", str(t))


def pixels_of(page, rgb: tuple[int, int, int]) -> int:
    """Pixels of colour ``rgb`` on the replay canvas."""
    return page.evaluate("""([r, g, b]) => {
        const c = document.getElementById('replay');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let n = 0;
        for (let i = 0; i < d.length; i += 4)
            if (d[i] === r && d[i + 1] === g && d[i + 2] === b) n++;
        return n;
    }""", list(rgb))


def loop_pixels(page) -> int:
    """Pixels of the loop-closure colour (#d81b60) on the replay canvas."""
    return pixels_of(page, (0xd8, 0x1b, 0x60))


def test_loop_closures_are_a_layer_of_the_replay(tmp_path):
    """A graph mapper's loop edges: drawn once closed, toggled, listed as events; a run
    without any shows no such toggle."""
    if not CHROMIUM.exists():
        pytest.skip("no browser: Debian chromium is not installed at /usr/bin/chromium")
    sync_api = pytest.importorskip("playwright.sync_api")
    from factories import box, room
    world = room(box(0.5, 0.8, 1.1, 1.4), box(-1.5, -1.0, -1.0, -0.2),
                 box(1.2, -1.6, 1.8, -1.2))
    result = play(world, "frontier", "graph", contest="mie443-2026", time_limit_s=90,
                  out=tmp_path / "graph")
    loops = page_data(tmp_path / "graph" / "report.html")["replay"]["loops"]
    assert len(loops) == result.metrics["loop_closures"] >= 1
    closed = loops[0][0]
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 1000})
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto((tmp_path / "graph" / "report.html").resolve().as_uri())
            assert page.locator("#layer-loops-label").is_visible()

            seek(page, max(closed - 1.0, 0.0))
            assert loop_pixels(page) == 0  # not closed yet
            seek(page, 90)
            assert loop_pixels(page) > 20
            page.click("#layer-loops")
            assert loop_pixels(page) == 0
            assert "loop closed" in page.locator("#events").inner_text()
            # A mapper with no graph: no loop toggle.
            plain = play(world, "frontier", "odometry", time_limit_s=5, out=tmp_path / "plain")
            assert plain.status == "completed"
            page.goto((tmp_path / "plain" / "report.html").resolve().as_uri())
            assert not page.locator("#layer-loops-label").is_visible()
            assert errors == []
        finally:
            browser.close()
