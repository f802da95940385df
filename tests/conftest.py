"""Shared fixtures.

``shared_data`` is the one way tests reach the real motion capture in ``../shared/data``; where
that is absent (a fresh clone) it falls back on the datasets fetched with ``motionviewer data
fetch bandai`` / ``cmu142`` (laid out under the same folder names), and a test needing a file
neither has (the CMU ASF/AMC clips) is skipped with the reason. With nothing found the test is
skipped, and in CI (``CI=true``) it fails.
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


class _FetchedData(type(Path())):
    """The fetched datasets as a shared-data folder: a path below it that does not exist skips
    the test (the fetchable datasets hold the BVH clips, not the CMU ASF/AMC ones)."""

    def __truediv__(self, key):
        p = super().__truediv__(key)
        if not p.exists():
            pytest.skip(f"{p.relative_to(self)} is not among the datasets fetched with `motionviewer data fetch` "
                        f"(only {SHARED_DATA} has it)")
        return p


def _fetched_data(tmp_path_factory):
    """A folder laid out like ../shared/data over the fetched datasets, or None."""
    from motionviewer import datasets

    try:
        found = {sub: datasets.dataset_dir(name) for name, sub in (("bandai", "bandai-walks"), ("cmu142", "cmu-142"))
                 if datasets.is_fetched(name)}
    except Exception:  # noqa: BLE001 - an unusable data folder is the same as none
        return None
    if not found:
        return None
    root = tmp_path_factory.mktemp("fetched-data")
    for sub, folder in found.items():
        (root / sub).symlink_to(folder, target_is_directory=True)
    return _FetchedData(root)


@pytest.fixture(scope="session")
def shared_data(tmp_path_factory) -> Path:
    """Folder of the real clips (``bandai-walks/``, ``cmu-142/``, ``cmu-asf-amc/``)."""
    if (SHARED_DATA / "SHA256SUMS").is_file():
        return SHARED_DATA
    fetched = _fetched_data(tmp_path_factory)
    if fetched is not None:
        return fetched
    msg = (f"real motion capture not found at {SHARED_DATA} (set MOTIONVIEWER_SHARED_DATA) and no dataset fetched "
           "(motionviewer data fetch all)")
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(msg + " - CI must have ../shared/data")
    pytest.skip(msg)


def _pins() -> dict[str, str]:
    """``{distribution: version}`` of the ``dev`` extra's exact pins in pyproject.toml."""
    import re
    import tomllib

    dev = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["optional-dependencies"]["dev"]
    return {m.group(1).lower(): m.group(2) for m in (re.fullmatch(r"([A-Za-z0-9_.-]+)==(\S+)", d) for d in dev) if m}


def require_pinned(dist: str) -> None:
    """Skip the calling test unless ``dist`` is installed at the ``dev`` extra's pinned version.

    A checker's verdict depends on its version: a test gated on whatever release is newest breaks
    every fresh clone the day a new one appears (issue 24). ``.ci/run`` installs the pins
    (``pip install -e ".[dev]"``), so there these tests always run.
    """
    from importlib import metadata

    pin = _pins()[dist.lower()]
    try:
        have = metadata.version(dist)
    except metadata.PackageNotFoundError:
        pytest.skip(f"{dist} is not installed; it runs at its pin {dist}=={pin} (pip install -e '.[dev]')")
    if have != pin:
        pytest.skip(f"{dist} {have} is installed, not the pinned {pin}: its verdict would not be the project's "
                    "(pip install -e '.[dev]')")


@pytest.fixture
def pinned():
    """``pinned("mypy")`` skips the test unless the ``dev`` extra's pin of it is installed."""
    return require_pinned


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
