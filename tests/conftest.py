"""Shared fixtures.

``shared_data`` is the one way tests reach the real motion capture in ``../shared/data``: where
it is absent (a fresh clone) the test is skipped with the reason; in CI (``CI=true``) it fails.
"""

from __future__ import annotations

import functools
import http.server
import os
import threading
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("MOTIONVIEWER_SHARED_DATA", ROOT.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Folder of the real clips (``bandai-walks/``, ``cmu-142/``, ``cmu-asf-amc/``)."""
    if not (SHARED_DATA / "SHA256SUMS").is_file():
        msg = f"real motion capture not found at {SHARED_DATA} (set MOTIONVIEWER_SHARED_DATA)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg + " - CI must have ../shared/data")
        pytest.skip(msg)
    return SHARED_DATA


@pytest.fixture(scope="session")
def bandai_normal(shared_data):
    return shared_data / "bandai-walks" / "dataset-1_walk_normal_001.bvh"


@pytest.fixture(scope="session")
def bandai_old(shared_data):
    return shared_data / "bandai-walks" / "dataset-1_walk_old_001.bvh"


@pytest.fixture(scope="session")
def cmu_happy(shared_data):
    return shared_data / "cmu-142" / "142_08.bvh"


@pytest.fixture(scope="session")
def cmu_clumsy(shared_data):
    return shared_data / "cmu-142" / "142_02.bvh"


class _Handler(http.server.SimpleHTTPRequestHandler):
    """Serves a folder; can replace one file's bytes (a corrupted download) and counts requests."""

    corrupt = {}  # URL path -> bytes served instead
    requests = []

    def do_GET(self):  # noqa: N802 - http.server's name
        type(self).requests.append(self.path)
        body = type(self).corrupt.get(self.path)
        if body is None:
            return super().do_GET()
        self.send_response(200)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):  # keep the test output clean
        pass


@pytest.fixture()
def server(shared_data):
    """A local HTTP server on 127.0.0.1 serving ../shared/data (the upstream file names and bytes),
    standing in for the datasets' upstream URLs; ``server.handler.corrupt`` swaps a file's bytes."""
    handler = type("Handler", (_Handler,), {"corrupt": {}, "requests": []})
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(handler, directory=str(shared_data)))
    thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    httpd.handler = handler
    httpd.url = f"http://127.0.0.1:{httpd.server_address[1]}/"
    try:
        yield httpd
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join(5)


@pytest.fixture()
def cache(tmp_path, monkeypatch):
    """An empty data folder; the environment cannot point anywhere else."""
    from motionviewer import datasets

    for var in list(os.environ):
        if var.startswith(datasets.ENV_URL_PREFIX) or var == datasets.ENV_DIR:
            monkeypatch.delenv(var)
    return tmp_path / "data"
