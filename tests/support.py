"""What the tests share that is not a fixture: the repository's paths, the shipped configs,
and opening a page in headless Chromium (fixtures live in the ``conftest.py`` files)."""

from __future__ import annotations

import functools
import json
import re
import subprocess
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
STUDIES = ROOT / "studies"
DATA = ROOT / "tests" / "data"


@functools.cache
def _shipped(name: str) -> dict[str, Any]:
    from vacts_design.config.loading import load_system

    return load_system(CONFIGS / name)


def shipped_config(name: str) -> dict[str, Any]:
    """The validated config ``configs/NAME`` (loaded once per session; a deep copy)."""
    import copy

    return copy.deepcopy(_shipped(name))


def page_requests(netlog: Path) -> list[str]:
    """URLs the *page* requested (browser-internal requests have no origin)."""
    text = netlog.read_text(encoding="utf-8", errors="replace").rstrip().rstrip(",")
    try:
        log = json.loads(text)
    except ValueError:  # the log may lack its closing brackets
        log = json.loads(text + "]}")
    names = {v: k for k, v in log["constants"]["logEventTypes"].items()}
    urls = []
    for ev in log.get("events", []):
        params = ev.get("params") or {}
        if names.get(ev.get("type")) == "URL_REQUEST_START_JOB" and "url" in params:
            if params.get("initiator") != "not an origin":
                urls.append(params["url"])
    return urls


def open_in_chromium(
    chromium: str,
    page: Path,
    tmp: Path,
    fragment: str = "",
    budget_ms: int = 5000,
    window: tuple[int, int] | None = None,
) -> tuple[dict[str, str], list[str]]:
    """Load ``page`` in headless Chromium with no network: the ``data-*`` attributes of its
    ``<body>`` after the page's scripts ran, and the URLs the page requested.

    ``fragment`` is appended to the URL (``#selftest``); ``budget_ms`` is the virtual time
    the page gets; ``window``: its size in CSS pixels (Chromium's default otherwise)."""
    tmp.mkdir(parents=True, exist_ok=True)
    netlog = tmp / "netlog.json"
    cmd = [
        chromium,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        f"--user-data-dir={tmp / 'profile'}",
        "--host-resolver-rules=MAP * ~NOTFOUND",  # nothing can leave the machine anyway
        f"--log-net-log={netlog}",
        f"--virtual-time-budget={budget_ms}",
        *([f"--window-size={window[0]},{window[1]}"] if window else []),
        "--dump-dom",
        page.resolve().as_uri() + fragment,
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    body = re.search(r"<body\b([^>]*)>", proc.stdout)
    assert body, proc.stdout[:500]
    attrs = dict(re.findall(r"data-([a-z-]+)=\"([^\"]*)\"", body.group(1)))
    return attrs, page_requests(netlog) if netlog.is_file() else []


def screenshot_in_chromium(
    chromium: str, page: Path, out: Path, tmp: Path, size: tuple[int, int] = (1200, 900)
) -> Path:
    """A PNG screenshot of ``page`` (headless Chromium, no network) written to ``out``."""
    tmp.mkdir(parents=True, exist_ok=True)
    cmd = [
        chromium,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--no-first-run",
        "--hide-scrollbars",
        f"--user-data-dir={tmp / 'profile'}",
        "--host-resolver-rules=MAP * ~NOTFOUND",
        "--virtual-time-budget=8000",
        f"--window-size={size[0]},{size[1]}",
        f"--screenshot={out}",
        page.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and out.is_file(), proc.stderr[-2000:]
    return out


#: The widest a report shows a figure (CSS px) and the CSS pixels of an inch; the PNG a
#: report embeds is drawn at 150 dpi (``save_figure``).
REPORT_WIDTH_PX = 900
CSS_PX_PER_INCH = 96
REPORT_DPI = 150


def displayed_scale(fig: Any) -> float:
    """How much a report scales the text of ``fig``: its 150-dpi PNG shown at most
    :data:`REPORT_WIDTH_PX` wide, an inch being 96 CSS px (1: shown at its nominal size)."""
    width_in = float(fig.get_figwidth())
    return min(REPORT_WIDTH_PX, width_in * REPORT_DPI) / (width_in * CSS_PX_PER_INCH)


def drawn_texts(fig: Any) -> list[tuple[Any, Any]]:
    """Every text ``fig`` draws when laid out and drawn at the reports' 150 dpi, with its
    box in display pixels (of an annotation, the text alone, not its line): what the reader
    sees, tick labels outside the axes' limits and texts of hidden axes left out."""
    from matplotlib.text import Text

    drawn: list[tuple[Any, Any]] = []
    draw = Text.draw

    def recording(self, renderer):
        draw(self, renderer)
        if self.get_visible() and self.get_text().strip():
            drawn.append((self, Text.get_window_extent(self, renderer)))

    fig.set_dpi(REPORT_DPI)
    Text.draw = recording  # type: ignore[method-assign]
    try:
        fig.canvas.draw()
    finally:
        Text.draw = draw  # type: ignore[method-assign]
    return drawn


def overlapping_texts(drawn: list[tuple[Any, Any]]) -> list[tuple[str, str]]:
    """The pairs of :func:`drawn_texts` whose boxes overlap."""
    out = []
    for i, (t1, b1) in enumerate(drawn):
        for t2, b2 in drawn[i + 1 :]:
            if b1.overlaps(b2):
                out.append((t1.get_text(), t2.get_text()))
    return out
