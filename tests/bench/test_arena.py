"""``mrcr arena``: the real Planner Arena app served on localhost with our database,
its page opened in headless Chromium, and the server stopped again."""

from __future__ import annotations

import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
from click.testing import CliRunner

from mrcr_ompl.cli import main
from tests.bench.test_report import PLANNERS, database  # noqa: F401 - the fixture
from tests.helpers import ROOT

pytest.importorskip("plannerarena", reason="the arena extra is not installed (pip install 'mrcr-ompl[arena]')")

#: Seconds to wait for the server to answer.
START_TIMEOUT = 60.0


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def chromium() -> str | None:
    return next((found for name in ("chromium", "chromium-browser", "google-chrome")
                 if (found := shutil.which(name))), None)


def fetch(url: str) -> str | None:
    try:
        with urllib.request.urlopen(url, timeout=5.0) as response:
            return response.read().decode("utf-8", errors="replace")
    except (urllib.error.URLError, ConnectionError, TimeoutError):
        return None


@pytest.fixture
def served(database: Path):  # noqa: F811 - the fixture imported above
    """``mrcr arena DB --port P`` in its own process; stopped with Ctrl-C (SIGINT) after the test."""
    port = free_port()
    server = subprocess.Popen([sys.executable, "-m", "mrcr_ompl.cli", "arena", str(database), "--port", str(port)],
                              cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}/"
    deadline = time.monotonic() + START_TIMEOUT
    page = None
    while page is None and time.monotonic() < deadline and server.poll() is None:
        time.sleep(0.5)
        page = fetch(url)
    try:
        said = server.stdout.read() if server.poll() is not None and server.stdout else b""
        assert page is not None, f"Planner Arena did not answer on {url}: {said!r}"
        yield {"url": url, "page": page, "port": port, "server": server}
    finally:
        if server.poll() is None:
            server.send_signal(signal.SIGINT)
            try:
                server.wait(timeout=20.0)
            except subprocess.TimeoutExpired:
                server.kill()
                server.wait()


def test_planner_arena_serves_its_page_on_localhost_and_stops_on_ctrl_c(served) -> None:
    assert "<title>Planner Arena</title>" in served["page"] or "Planner Arena" in served["page"]
    server = served["server"]
    server.send_signal(signal.SIGINT)
    assert server.wait(timeout=20.0) == 0
    assert fetch(served["url"]) is None
    with socket.socket() as probe:  # the port is free again, for a server as uvicorn binds one
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        probe.bind(("127.0.0.1", served["port"]))
        probe.listen()


def test_the_page_in_headless_chromium_lists_our_planners(served, tmp_path: Path) -> None:
    browser = chromium()
    if browser is None:
        pytest.skip("no Chromium on this machine (Debian's chromium package; .ci/run installs it when apt can)")
    # Shiny renders the planner list over its websocket once the page's scripts run;
    # the virtual time budget lets them, and the DOM is dumped after.
    done = subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                           f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=20000", "--dump-dom",
                           served["url"]], capture_output=True, text=True, timeout=120.0)
    assert done.returncode == 0, done.stderr[-2000:]
    for planner in PLANNERS:
        assert f'value="{planner}"' in done.stdout, f"{planner} not on the page"


def test_a_port_in_use_is_exit_2_saying_so(database: Path) -> None:  # noqa: F811
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        result = CliRunner().invoke(main, ["arena", str(database), "--port", str(port)])
    assert result.exit_code == 2
    assert f"--port {port}: port {port} on 127.0.0.1 is already in use" in result.output


def test_a_file_that_is_not_a_planner_arena_database_is_exit_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.db"
    bad.write_text("no")
    result = CliRunner().invoke(main, ["arena", str(bad), "--port", str(free_port())])
    assert result.exit_code == 2
    assert "not an SQLite database" in result.output
