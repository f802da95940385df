"""Dataset fetch against hostile servers (issue 15): every download is bounded by the registry's
size, a stall timeout and a deadline; nothing is left behind by a failed or interrupted fetch; a
FIFO or a link to /dev/zero in a cached file's place is never read."""

from __future__ import annotations

import gzip
import hashlib
import http.server
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace

import pytest

from motionviewer import datasets
from motionviewer.datasets import DatasetError, fetch

BODY = bytes(range(256)) * 200  # 51,200 bytes
SHA = hashlib.sha256(BODY).hexdigest()


class Hostile(http.server.BaseHTTPRequestHandler):
    mode = "ok"

    def do_GET(self):  # noqa: N802 - http.server's name
        mode = type(self).mode
        if mode == "404":
            self.send_error(404)
            return
        self.send_response(200)
        if mode == "bomb":  # a gzip body that inflates far beyond the registry's size
            body = gzip.compress(bytes(50 * 2**20), compresslevel=9)
            self.send_header("Content-Encoding", "gzip")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)
            return
        if mode == "huge_length":
            self.send_header("Content-Length", str(10 * 2**30))
        elif mode in ("ok", "trickle", "stall"):
            self.send_header("Content-Length", str(len(BODY)))
        self.end_headers()
        try:
            if mode == "ok" or mode == "huge_length":
                self.wfile.write(BODY)
            elif mode == "endless":
                while True:
                    self.wfile.write(b"x" * 65536)
            elif mode == "trickle":
                for b in BODY:
                    self.wfile.write(bytes([b]))
                    self.wfile.flush()
                    time.sleep(0.05)
            elif mode == "stall":
                self.wfile.write(BODY[:100])
                self.wfile.flush()
                time.sleep(30)
        except (BrokenPipeError, ConnectionResetError):
            pass

    def log_message(self, *args):
        pass


@pytest.fixture()
def hostile(tmp_path, monkeypatch):
    handler = type("H", (Hostile,), {"mode": "ok"})
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    httpd.daemon_threads = True
    thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    base = datasets.DATASETS["bandai"]
    tiny = replace(base, name="tiny", files={"a.bvh": (SHA, len(BODY))}, clips={"a": "a.bvh"},
                   base_url=f"http://127.0.0.1:{httpd.server_address[1]}/")
    monkeypatch.setitem(datasets.DATASETS, "tiny", tiny)
    for var in list(os.environ):
        if var.startswith(datasets.ENV_URL_PREFIX) or var == datasets.ENV_DIR:
            monkeypatch.delenv(var)
    httpd.handler = handler
    httpd.root = tmp_path / "data"
    try:
        yield httpd
    finally:
        httpd.shutdown()
        httpd.server_close()


def _left(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*")) if root.exists() else []


def test_a_good_server_still_works(hostile):
    folder = fetch("tiny", data_dir=hostile.root, progress=False)
    assert (folder / "a.bvh").read_bytes() == BODY


@pytest.mark.parametrize("mode, fragment", [
    ("endless", "more than the 51,200 bytes"),
    ("bomb", "more than the 51,200 bytes"),
    ("huge_length", "announces 10,737,418,240 bytes"),
    ("404", "HTTP 404"),
])
def test_bounded_downloads_leave_nothing(hostile, mode, fragment):
    hostile.handler.mode = mode
    t0 = time.monotonic()
    with pytest.raises(DatasetError, match=fragment):
        fetch("tiny", data_dir=hostile.root, progress=False)
    assert time.monotonic() - t0 < 30
    assert _left(hostile.root) == []  # no temporary, and no empty dataset folder


def test_stall_timeout(hostile):
    hostile.handler.mode = "stall"
    with pytest.raises(DatasetError, match="sent nothing for 1 s"):
        fetch("tiny", data_dir=hostile.root, progress=False, timeout=1)
    assert _left(hostile.root) == []


def test_deadline_against_a_trickle(hostile):
    hostile.handler.mode = "trickle"  # one byte every 50 ms never stalls
    with pytest.raises(DatasetError, match="too slow"):
        fetch("tiny", data_dir=hostile.root, progress=False, deadline=1.5)
    assert _left(hostile.root) == []


@pytest.mark.parametrize("kind", ["fifo", "dev_zero"])
def test_a_cache_file_that_is_not_a_file_is_replaced_not_read(hostile, kind):
    folder = hostile.root / "tiny"
    folder.mkdir(parents=True)
    if kind == "fifo":
        os.mkfifo(folder / "a.bvh")
    else:
        (folder / "a.bvh").symlink_to("/dev/zero")
    fetch("tiny", data_dir=hostile.root, progress=False)
    assert (folder / "a.bvh").read_bytes() == BODY
    assert datasets.status("tiny", hostile.root, verify=True)["fetched"]


def test_sigterm_during_a_fetch_leaves_nothing(hostile):
    hostile.handler.mode = "trickle"
    code = ("import sys\nfrom dataclasses import replace\nfrom motionviewer import datasets\n"
            f"datasets.DATASETS['tiny'] = replace(datasets.DATASETS['bandai'], name='tiny', "
            f"files={{'a.bvh': ({SHA!r}, {len(BODY)})}}, clips={{'a': 'a.bvh'}}, "
            f"base_url={datasets.DATASETS['tiny'].base_url!r})\n"
            "from motionviewer.cli import main\n"
            f"sys.exit(main(['data', 'fetch', 'tiny', '--dir', {str(hostile.root)!r}, '--no-progress']))\n")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    for _ in range(100):  # until its temporary exists
        time.sleep(0.1)
        if any(".part" in n for n in _left(hostile.root)):
            break
    p.send_signal(signal.SIGTERM)
    assert p.wait(30) == 128 + signal.SIGTERM
    assert _left(hostile.root) == []
