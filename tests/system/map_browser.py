"""Drives headless Chromium through the live map; run by tests/system/test_map_browser.py inside
the test's own network namespace (loopback only).  One JSON line per step on stdout; the test
answers ``killed`` on stdin once it has killed the daemon this script names.

    python -m tests.system.map_browser URL ROSTER KILL_UAV HOLD_UAV SCREENSHOT
"""

from __future__ import annotations

import json
import sys
import tempfile
import time

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.common.exceptions import WebDriverException
from selenium.webdriver.common.by import By

from tests.wait import wait_for

CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"


def step(name: str, **fields) -> None:
    print(json.dumps({"step": name, **fields}), flush=True)


def wait(driver, script: str, timeout_s: float, what: str):
    """Poll a JavaScript expression in the page until it is truthy; fail naming ``what``."""
    return wait_for(lambda: driver.execute_script(f"return ({script});"), timeout_s, what, 0.1)


def opened(driver, url: str) -> bool:
    """The map's page loaded (False while the launcher has not started it yet: refused)."""
    try:
        driver.get(url)
    except WebDriverException:
        return False
    return driver.title == "fleet: live map"


def browser(profile: str) -> webdriver.Chrome:
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--disable-dev-shm-usage", "--window-size=1400,900",
                 f"--user-data-dir={profile}"):
        opts.add_argument(flag)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


def main(argv: list[str]) -> int:
    url, roster = argv[0], [int(u) for u in argv[1].split(",")]
    kill_uav, hold_uav, shot = int(argv[2]), int(argv[3]), argv[4]
    with tempfile.TemporaryDirectory() as profile:
        driver = browser(profile)
        try:
            # the launcher starts the map after the simulator
            wait_for(lambda: opened(driver, url), 60, f"the map at {url} to answer", 0.5)
            cards = " && ".join(
                f"document.querySelector('#drone-card-{u}')?.dataset.status === 'alive' && "
                f"['search','picking','go_to_drop','waiting_to_drop','drop']"
                f".includes(document.querySelector('#drone-card-{u}').dataset.state)" for u in roster)
            wait(driver, cards, 90, "every drone shown alive and flying its mission")
            states = driver.execute_script(
                "return [...document.querySelectorAll('.drone-card')].map(c => [c.dataset.uav, c.dataset.state]);")
            step("all_shown", states=states)

            pos = "[...document.querySelectorAll('#layer-drones .drone')].map(g => [g.dataset.uav, g.dataset.e, g.dataset.n])"
            before = driver.execute_script(f"return {pos};")
            time.sleep(2.0)  # a span of flight to compare positions over, not a wait for a condition
            after = driver.execute_script(f"return {pos};")
            moved = [b[0] for b, a in zip(before, after) if b[1:] != a[1:]]
            step("positions", before=before, after=after, moved=moved)

            driver.save_screenshot(shot.replace(".png", "-flying.png"))
            rate = driver.execute_script("return window.fleetMap.times.length / 2;")
            step("feed_rate", per_s=rate)

            step("kill", uav=kill_uav)
            assert sys.stdin.readline().strip() == "killed"
            t0 = time.monotonic()
            wait(driver, f"document.querySelector('#drone-card-{kill_uav}').dataset.status === 'lost'",
                 10, f"drone {kill_uav} shown lost")
            step("lost_shown", after_s=round(time.monotonic() - t0, 2),
                 svg_status=driver.execute_script(
                     f"return document.querySelector('#drone-{kill_uav}').dataset.status;"))

            driver.find_element(By.CSS_SELECTOR,
                                f'.buttons[data-uav="{hold_uav}"] button[data-verb="hold"]').click()
            wait(driver, "document.getElementById('confirm').open", 5, "the confirmation dialog")
            driver.find_element(By.ID, "confirm-ok").click()
            wait(driver, "document.querySelector('.command[data-verb=\"hold\"]')?.dataset.done === 'true'",
                 10, "the hold command's answers")
            answers = driver.execute_script(
                "return [...document.querySelectorAll('.command .ack')].map(a => [a.dataset.uav, a.dataset.answer]);")
            step("hold_answers", answers=answers)
            t0 = time.monotonic()
            wait(driver, f"document.querySelector('#drone-card-{hold_uav}').dataset.state === 'hold'",
                 10, f"drone {hold_uav} shown in hold")
            step("hold_shown", after_s=round(time.monotonic() - t0, 2))

            resources = driver.execute_script(
                "return performance.getEntriesByType('resource').map(r => r.name);")
            step("resources", names=resources, page=driver.current_url)
            driver.save_screenshot(shot)
            step("screenshot", path=shot)
        finally:
            driver.quit()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
