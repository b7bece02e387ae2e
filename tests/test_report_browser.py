"""The report page in a real headless browser (Debian's chromium): loads with no console
message, shows both tables, fetches nothing it does not have; a screenshot is taken."""

from __future__ import annotations

import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import cv2
import pytest

from test_report_stage import add_keypoints, report
from test_evaluate_stage import evaluate, make_run

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
    "--enable-logging=stderr", "--v=0",
]

pytestmark = pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="chromium not installed")


def chromium(profile: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                          capture_output=True, text=True, timeout=120, check=False)


class Dom(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tables: list[str] = []
        self.sources: list[str] = []
        self.cells = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self.tables.append(a.get("data-table", ""))
        if tag == "td":
            self.cells += 1
        for key in ("src", "href"):
            if key in a:
                self.sources.append(a[key])


def console_lines(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ":CONSOLE" in ln]


def test_console_detection_catches_a_script_error(tmp_path):
    page = tmp_path / "bad.html"
    page.write_text("<html><body><script>console.error('boom'); nope();</script></body></html>")
    run = chromium(tmp_path / "profile", "--dump-dom", page.as_uri())
    assert len(console_lines(run.stderr)) == 2  # the check below would see a broken page


def test_report_loads_in_headless_chromium_and_shows_the_tables(tmp_path):
    log, run = make_run(tmp_path)
    add_keypoints(log, run)
    evaluate(log, run)
    out = report(log, run)
    index = out / "index.html"
    dump = chromium(tmp_path / "profile", "--dump-dom", index.as_uri())
    assert dump.returncode == 0, dump.stderr[-2000:]
    assert console_lines(dump.stderr) == []
    dom = Dom()
    dom.feed(dump.stdout)
    assert dom.tables == ["main", "split", "pedestrian"]
    assert dom.cells >= 4 * 13 + 4 * 9
    assert "Physics, masked (ours)" in dump.stdout
    for src in dom.sources:  # everything is embedded or a file beside the page: no network
        assert src.startswith("data:") or (out / src).is_file(), src
    shot = tmp_path / "report.png"
    snap = chromium(tmp_path / "profile2", f"--screenshot={shot}", "--window-size=1280,1600", index.as_uri())
    assert snap.returncode == 0 and console_lines(snap.stderr) == []
    image = cv2.imread(str(shot))
    assert image.shape[:2] == (1600, 1280)
    assert image.std() > 10  # not a blank page
