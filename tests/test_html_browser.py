"""The leaderboard page in a real browser: headless Chromium driven by selenium.

Chromium and its driver come from Debian's packages (``apt-get install chromium
chromium-driver``; ``.ci/run`` installs them when missing). The page is opened from ``file://``
with the network off for the browser, as a user would open it offline.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

CHROMEDRIVER = shutil.which("chromedriver")
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

if CHROMEDRIVER is None or CHROMIUM is None:  # pragma: no cover - CI installs both
    pytest.fail(
        "the browser tests need Debian's chromium and chromium-driver: "
        "apt-get install chromium chromium-driver",
        pytrace=False,
    )

from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402

from medrob_gym.leaderboard import run_leaderboard  # noqa: E402


@pytest.fixture(scope="module")
def page(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("lb")
    run = run_leaderboard(
        "quick",
        out=out,
        envs=["MedRob/Tracking-v1", "MedRob/PIDTuning-v0"],
        agents=["none", "nlms", "rls", "random", "ziegler-nichols", "search"],
        workers=2,
        progress=False,
    )
    assert run.files["html"] == out / "index.html"
    return out


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM  # type: ignore[assignment]
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1200,1600"):
        options.add_argument(arg)
    # Chromium leaves a folder (org.chromium.Chromium.*) in its temp dir at every start: the
    # driver and the browser get pytest's temporary folder as theirs
    tmp = str(tmp_path_factory.mktemp("chromium"))
    service = Service(executable_path=CHROMEDRIVER, env={**os.environ, "TMPDIR": tmp})
    driver = webdriver.Chrome(service=service, options=options)
    yield driver
    driver.quit()


def _table_rows(browser, caption: str) -> list[str]:  # type: ignore[no-untyped-def]
    table = browser.find_element(By.XPATH, f"//table[caption[normalize-space()='{caption}']]")
    return [
        tr.get_attribute("data-agent") for tr in table.find_elements(By.CSS_SELECTOR, "tbody tr")
    ]


def test_every_row_of_the_json_is_on_the_page(page: Path, browser) -> None:  # type: ignore[no-untyped-def]
    browser.get((page / "index.html").as_uri())
    rows = json.loads((page / "leaderboard.json").read_text())["rows"]
    on_page = [
        (tr.find_element(By.XPATH, "ancestor::table/caption").text, tr.get_attribute("data-agent"))
        for tr in browser.find_elements(By.CSS_SELECTOR, "table.leaderboard tbody tr")
    ]
    expected = [
        (
            r["env"]
            + (f", dataset {r['dataset']}" if r["dataset"] else "")
            + (f", {r['split']} split" if r["split"] else ""),
            r["agent"],
        )
        for r in rows
    ]
    assert sorted(on_page) == sorted(expected)
    assert len(on_page) == len(rows) > 10


def test_clicking_a_header_sorts_the_rows_by_that_column(page: Path, browser) -> None:  # type: ignore[no-untyped-def]
    browser.get((page / "index.html").as_uri())
    caption = "MedRob/Tracking-v1, dataset extmarker, test split"
    table = browser.find_element(By.XPATH, f"//table[caption[normalize-space()='{caption}']]")
    heads = [th.text for th in table.find_elements(By.CSS_SELECTOR, "thead th")]
    col = next(i for i, h in enumerate(heads) if h.startswith("µs/step"))
    ranked = _table_rows(browser, caption)

    def column() -> list[float]:
        return [
            float(tr.find_elements(By.TAG_NAME, "td")[col].get_attribute("data-sort"))
            for tr in table.find_elements(By.CSS_SELECTOR, "tbody tr")
        ]

    button = table.find_elements(By.CSS_SELECTOR, "thead th button")[col]
    button.click()
    up = column()
    assert up == sorted(up) and _table_rows(browser, caption) != ranked
    button.click()
    down = column()
    assert down == sorted(down, reverse=True)
    # back to rank order by the rank column
    table.find_elements(By.CSS_SELECTOR, "thead th button")[0].click()
    assert _table_rows(browser, caption) == ranked


def test_every_image_loads_and_has_an_alt_text(page: Path, browser) -> None:  # type: ignore[no-untyped-def]
    browser.get((page / "index.html").as_uri())
    images = browser.find_elements(By.TAG_NAME, "img")
    replays = [i for i in images if i.get_attribute("alt").startswith("replay of")]
    # return bars and an episode plot per env, and a replay of the top 3 of each of the 3 tables
    assert len(images) - len(replays) == 4 and len(replays) == 9
    for img in images:
        browser.execute_script("arguments[0].scrollIntoView();", img)
        browser.execute_script(
            "return arguments[0].complete || new Promise(r => arguments[0].onload = r);", img
        )
        assert browser.execute_script("return arguments[0].naturalWidth;", img) > 0, img
        assert img.get_attribute("alt").strip()


def test_the_page_needs_nothing_from_the_network(page: Path) -> None:
    text = (page / "index.html").read_text(encoding="utf-8")
    assert "http://" not in text and "https://" not in text and "//cdn" not in text
    assert '<th scope="col">' in text  # table headers for screen readers


def test_a_screenshot_is_not_blank(page: Path, browser, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from PIL import Image

    browser.get((page / "index.html").as_uri())
    shot = tmp_path / "page.png"
    assert browser.save_screenshot(str(shot))
    pixels = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert pixels.std() > 10  # text and tables on a white page, not an empty or error page
    assert (pixels < 128).mean() > 0.01


def test_no_html_writes_no_page(tmp_path: Path) -> None:
    from medrob_gym import cli

    args = ["leaderboard", "--envs", "MedRob/PIDTuning-v0", "--agents", "random", "--no-plots"]
    assert cli.main([*args, "--out", str(tmp_path / "a"), "--no-html"]) == 0
    assert not (tmp_path / "a" / "index.html").exists()
    assert cli.main([*args, "--out", str(tmp_path / "b")]) == 0
    assert (tmp_path / "b" / "index.html").is_file()
