"""``bilateral check --report`` in a real browser (`make test-browser`, not in `make test`):
headless Chromium and chromedriver (Debian's ``chromium`` and ``chromium-driver``) driven by
selenium.  The report of a failing check opens, its headline says how many checks fail, every
failure's PNG is loaded and has a sensible size on the page, and a screenshot is written next to
it (``report/screenshot.png``)."""

from __future__ import annotations

import shutil
import textwrap

import pytest

from bilateral.cli import main

CHROMIUM = shutil.which("chromium")
DRIVER = shutil.which("chromedriver")
pytestmark = pytest.mark.skipif(not (CHROMIUM and DRIVER), reason="needs Debian's chromium and chromium-driver")


@pytest.fixture(scope="module")
def report(request, tmp_path_factory):
    import os
    from pathlib import Path

    dist = os.environ.get("BILATERAL_TEST_DIST")  # as in tests/test_check.py: a dist/ built before
    native = (Path(dist) if dist else request.getfixturevalue("built_fmus")) / "bilateral-native.ssp"
    tmp = tmp_path_factory.mktemp("browser")
    checks = tmp / "checks.toml"
    checks.write_text(textwrap.dedent(f"""\
        [defaults]
        system = "{native}"
        stop = 0.5
        step = 0.002
        [[case]]
        name = "nf"
        parameter_set = "noise-free"
        requirements = ["all(controller.status == 0)", "rms(scan_mirror.theta - detector.theta, 0.2, 0.5) <= 0.01"]
        [[case]]
        name = "golden"
        parameter_set = "noise-free"
        requirements = ["all(controller.status == 0)"]
        [[case.reference]]
        file = "nf.csv"
        signals = ["scan_mirror.theta"]
        """))
    assert main(["check", str(checks), "--update-references", "-q"]) == 1  # (the rms requirement fails)
    perturbed = tmp / "perturbed.toml"
    perturbed.write_text(checks.read_text().replace('name = "golden"\n', 'name = "golden"\nset = {"controller.c_s" = 3.0}\n'))
    assert main(["check", str(perturbed), "--report", str(tmp / "report"), "-q"]) == 1
    return tmp / "report"


def test_the_report_reads_in_chromium(report):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1280,2000"):
        opts.add_argument(arg)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    try:
        driver.get((report / "index.html").as_uri())
        assert driver.title == "bilateral check"
        headline = driver.find_element(By.ID, "headline")
        assert headline.text == "bilateral check: 2 of 4 checks fail"
        assert "fail" in headline.get_attribute("class")
        images = driver.find_elements(By.TAG_NAME, "img")
        assert len(images) == 2 == len(list(report.glob("*.png")))
        for img in images:
            assert driver.execute_script("return arguments[0].complete && arguments[0].naturalWidth", img) == 640
            assert img.size["width"] >= 600  # drawn at its size, readable without zooming
        rows = driver.find_elements(By.CSS_SELECTOR, "tr.fail")
        assert len(rows) == 2 and all("FAIL" in r.text for r in rows)
        assert driver.save_screenshot(str(report / "screenshot.png"))
    finally:
        driver.quit()
