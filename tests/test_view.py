"""view.html in a real browser (headless Chromium through Playwright) and arm.gif."""

import json
import re
import shutil

import numpy as np
import pytest

from conftest import ROOT

playwright = pytest.importorskip("playwright.sync_api", reason="Playwright (the [test] extra) drives the browser")
BROWSER = next((path for name in ("chromium", "chromium-browser", "google-chrome")
                if (path := shutil.which(name))), None)
SHIPPED = sorted(p.parent.name for p in (ROOT / "results").glob("*/summary.json"))


@pytest.fixture(scope="module")
def views(tmp_path_factory):
    """Every shipped problem's results, copied, with view.html and arm.gif written by this code."""
    from geoplan.animation import write_animation
    from geoplan.view import write_view

    root = tmp_path_factory.mktemp("views")
    for name in SHIPPED:
        shutil.copytree(ROOT / "results" / name, root / name,
                        ignore=shutil.ignore_patterns("*.png", "*.gif", "view.html"))
        assert write_view(root / name) == root / name / "view.html"
    write_animation(root / "youbot_paper")
    return root


@pytest.fixture(scope="module")
def browser():
    if BROWSER is None:
        pytest.skip("no Chromium installed (.ci/run installs Debian's chromium)")
    with playwright.sync_playwright() as p:
        # WebGL by SwiftShader, Chromium's software renderer: no GPU needed
        launched = p.chromium.launch(executable_path=BROWSER, args=["--use-angle=swiftshader",
                                                                     "--enable-unsafe-swiftshader"])
        yield launched
        launched.close()


def pixels(png: bytes) -> np.ndarray:
    from io import BytesIO

    from PIL import Image

    return np.asarray(Image.open(BytesIO(png)).convert("RGB")).astype(int)


@pytest.mark.parametrize("name", SHIPPED)
def test_view_renders_offline_and_plays(name, views, browser):
    """view.html opens in Chromium with no console error or page error and no request beyond
    its own folder's files (the page and ../plotly.min.js); the arm at the start and at 60 % of
    the motion differ (in 0.05 % of the pixels at least, where the arm is), and the controls
    (play, pause, the ghost, the slider) are on the page."""
    page = browser.new_page(viewport={"width": 1100, "height": 700})
    problems, requests = [], []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda error: problems.append(str(error)))
    page.on("request", lambda r: requests.append(r.url))
    page.goto((views / name / "view.html").as_uri())
    page.wait_for_function("window.geoplanReady === true", timeout=60000)
    first = pixels(page.screenshot())
    page.evaluate("k => Plotly.animate(view, [figure.frames[k].name], {mode: 'immediate', "
                  "frame: {duration: 0, redraw: true}, transition: {duration: 0}})",
                  int(0.6 * (page.evaluate("figure.frames.length") - 1)))
    page.wait_for_timeout(200)
    later = pixels(page.screenshot())
    text = page.inner_text("body")
    page.close()
    assert problems == []
    assert {url for url in requests} <= {(views / name / "view.html").as_uri(), (views / "plotly.min.js").as_uri()}
    changed = np.abs(first - later).sum(axis=2) > 30
    assert changed.mean() >= 5e-4, changed.mean()
    for control in ("play", "pause", "joint-linear ghost"):
        assert control in text
    assert re.search(r"t = .* s = 0\.\d{3}", text)


def test_view_opens_at_the_time_in_its_address(views, browser):
    """view.html#t=1 opens at the last frame: its label says s = 1.000 (the paper's motion ends
    at the goal), and the t shown is the trajectory's duration."""
    page = browser.new_page(viewport={"width": 1100, "height": 700})
    page.goto((views / "youbot_paper" / "view.html").as_uri() + "#t=1")
    page.wait_for_function("window.geoplanReady === true", timeout=60000)
    text = page.inner_text("body")
    page.close()
    duration = json.loads((views / "youbot_paper" / "summary.json").read_text())["timing"]["duration_s"]
    assert f"t = {duration:.3f} s" in text and "s = 1.000" in text


def test_animation_has_enough_frames_and_pixels(views):
    """arm.gif: at least 40 frames of at least 800 x 500 px, and the arm moves between them."""
    from PIL import Image

    with Image.open(views / "youbot_paper" / "arm.gif") as gif:
        assert gif.n_frames >= 40 and gif.size[0] >= 800 and gif.size[1] >= 500
        gif.seek(0)
        first = np.asarray(gif.convert("RGB")).astype(int)
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB")).astype(int)
    assert (np.abs(first - last).sum(axis=2) > 30).mean() > 1e-3
