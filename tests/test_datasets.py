"""The dataset fetcher end to end against a local HTTP server that serves ``../shared/data``.

The server stands in for the upstream raw-file URLs (same file names, same bytes); the tests
fetch into a temporary cache folder, so nothing reaches the network or the user's cache.
"""

from __future__ import annotations

import hashlib
import os
import socket

import numpy as np
import pytest

from motionviewer import datasets
from motionviewer.core.io import load_motion
from motionviewer.datasets import DATASETS, DatasetError, clip_path, fetch, open_named, status

FOLDERS = {"bandai": "bandai-walks", "cmu142": "cmu-142"}


def _url(server, name):
    return server.url + FOLDERS[name] + "/"


def _sha256(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_registry_hashes_are_the_upstream_bytes(shared_data):
    sums = {}
    for line in (shared_data / "SHA256SUMS").read_text().splitlines():
        digest, rel = line.split(maxsplit=1)
        sums[rel.strip()] = digest
    for name, ds in DATASETS.items():
        for fname, (digest, size) in ds.files.items():
            rel = f"{FOLDERS[name]}/{fname}"
            assert sums[rel] == digest, rel
            assert (shared_data / rel).stat().st_size == size
            assert _sha256(shared_data / rel) == digest


@pytest.mark.parametrize("name", list(DATASETS))
def test_fetch_then_open_by_name_gives_the_shared_files(server, cache, shared_data, name):
    ds = DATASETS[name]
    assert not status(name, cache)["fetched"]
    folder = fetch(name, data_dir=cache, base_url=_url(server, name), progress=False)
    assert folder == cache / name
    st = status(name, cache, verify=True)
    assert st["fetched"] and not st["bad"] and sorted(st["present"]) == sorted(ds.files)
    for fname in ds.files:
        assert (folder / fname).read_bytes() == (shared_data / FOLDERS[name] / fname).read_bytes()
    assert ds.licence in (folder / "LICENSE.txt").read_text()
    assert ds.citation.strip().splitlines()[0] in (folder / "CITATION.txt").read_text()
    leftovers = [p.name for p in folder.iterdir() if p.name not in ds.files and p.name not in ("LICENSE.txt", "CITATION.txt")]
    assert leftovers == []
    # the first clip by name equals the shared file read directly
    clip, fname = next(iter(ds.clips.items()))
    m = open_named(f"{name}:{clip}", data_dir=cache)
    ref = load_motion(shared_data / FOLDERS[name] / fname)
    assert m.name == f"{name}:{clip}" and m.meta["dataset"] == name and m.meta["licence"] == ds.licence
    assert m.joint_names == ref.joint_names and m.parents == ref.parents and m.fps == ref.fps == ds.fps
    assert np.array_equal(m.positions, ref.positions)


def test_a_corrupted_download_is_rejected_and_not_cached(server, cache, shared_data):
    bad_file = "dataset-1_walk_old_001.bvh"
    good = (shared_data / "bandai-walks" / bad_file).read_bytes()
    server.handler.corrupt[f"/bandai-walks/{bad_file}"] = good[:-10] + b"0000000000"
    with pytest.raises(DatasetError, match=r"dataset-1_walk_old_001.bvh of bandai .* does not match its SHA-256.*not kept"):
        fetch("bandai", data_dir=cache, base_url=_url(server, "bandai"), progress=False)
    folder = cache / "bandai"
    assert not (folder / bad_file).exists()
    assert not [p for p in folder.iterdir() if p.name not in DATASETS["bandai"].files], "a temporary file was left"
    with pytest.raises(DatasetError, match="run `motionviewer data fetch bandai`"):
        open_named("bandai:walk_old_001", data_dir=cache)
    # once the server serves the right bytes, fetching again downloads only what is missing
    server.handler.corrupt.clear()
    server.handler.requests.clear()
    fetch("bandai", data_dir=cache, base_url=_url(server, "bandai"), progress=False)
    assert server.handler.requests == [f"/bandai-walks/{f}" for f in DATASETS["bandai"].files
                                       if f >= bad_file]
    assert open_named("bandai:walk_old_001", data_dir=cache).n_frames == 285


def test_a_file_changed_in_the_cache_is_caught_and_fetched_again(server, cache):
    fetch("bandai", data_dir=cache, base_url=_url(server, "bandai"), progress=False)
    path = cache / "bandai" / "dataset-1_walk_sad_001.bvh"
    data = bytearray(path.read_bytes())
    data[-3] = ord("9") if data[-3] != ord("9") else ord("8")
    path.write_bytes(bytes(data))  # same size: only the hash tells
    with pytest.raises(DatasetError, match="does not match its SHA-256.*data fetch bandai"):
        open_named("bandai:walk_sad_001", data_dir=cache)
    server.handler.requests.clear()
    fetch("bandai", data_dir=cache, base_url=_url(server, "bandai"), progress=False)
    assert server.handler.requests == ["/bandai-walks/dataset-1_walk_sad_001.bvh"]
    assert _sha256(path) == DATASETS["bandai"].files["dataset-1_walk_sad_001.bvh"][0]


def test_offline_is_one_clear_error(cache):
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    sock.close()  # nothing listens there now
    with pytest.raises(DatasetError, match=r"cannot reach http://127.0.0.1:\d+/ to download cmu142 \(offline"):
        fetch("cmu142", data_dir=cache, base_url=f"http://127.0.0.1:{port}/", progress=False)
    assert not status("cmu142", cache)["present"]


def test_a_server_error_names_the_status_and_url(server, cache):
    with pytest.raises(DatasetError, match=r"HTTP 404 for http://127.0.0.1:\d+/nowhere/142_02.bvh"):
        fetch("cmu142", data_dir=cache, base_url=server.url + "nowhere", progress=False)


def test_environment_variables_choose_folder_and_mirror(server, cache, monkeypatch):
    monkeypatch.setenv("MOTIONVIEWER_DATA_DIR", str(cache))
    monkeypatch.setenv("MOTIONVIEWER_DATA_URL_CMU142", _url(server, "cmu142"))
    assert datasets.data_root() == cache
    assert datasets.base_url_for("cmu142") == _url(server, "cmu142")
    assert datasets.base_url_for("bandai") == DATASETS["bandai"].base_url  # the others keep upstream
    assert datasets.base_url_for("cmu142", "http://mirror.example/x") == "http://mirror.example/x/"
    fetch("cmu142", progress=False)
    assert datasets.is_fetched("cmu142")
    # every place a file is taken now opens the clip by name
    from motionviewer.sources import open_motion

    m = open_motion("cmu142:142_08")
    assert m.name == "cmu142:142_08" and m.fps == 120.0 and m.n_frames == 3033
    assert open_motion("cmu142:142_08.bvh").name == "cmu142:142_08"


def test_default_folder_is_the_per_user_cache(cache):
    import platformdirs

    assert datasets.data_root() == platformdirs.user_cache_path("motionviewer") / "datasets"
    assert datasets.dataset_dir("bandai", "/somewhere") == datasets.Path("/somewhere/bandai")


@pytest.mark.parametrize("spec, words", [
    ("mocap:walk", ["unknown dataset 'mocap'", "bandai, cmu142"]),
    ("bandai:walk_fast_001", ["bandai has no clip 'walk_fast_001'", "walk_normal_001", "walk_tired_001"]),
    ("cmu142:142_12", ["cmu142 has no clip", "142_02, 142_08, 142_09"]),
    ("bandai:", ["not a dataset clip name", "bandai:walk_old_001"]),
])
def test_unknown_names_list_the_known_ones(cache, spec, words):
    with pytest.raises(DatasetError) as info:
        open_named(spec, data_dir=cache)
    for w in words:
        assert w in str(info.value)


def test_not_fetched_says_how_to_fetch(cache):
    with pytest.raises(DatasetError) as info:
        clip_path("bandai:walk_old_001", data_dir=cache)
    text = str(info.value)
    assert "run `motionviewer data fetch bandai`" in text and "CC BY-NC 4.0" in text and "\n" not in text


def test_an_unwritable_folder_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(DatasetError, match="cannot create the data folder"):
        fetch("bandai", data_dir=blocker, base_url="http://127.0.0.1:9/", progress=False)


def test_a_local_mirror_is_a_file_url(cache, shared_data, capsys):
    """``data fetch --url file:///dir/`` reads a local mirror (issue 24: requests raised InvalidSchema)."""
    from motionviewer.cli import main

    mirror = (shared_data / FOLDERS["bandai"]).resolve().as_uri() + "/"
    assert main(["data", "fetch", "bandai", "--url", mirror, "--dir", str(cache), "--no-progress"]) == 0, \
        capsys.readouterr().err
    st = status("bandai", cache, verify=True)
    assert st["fetched"] and not st["bad"]
    with pytest.raises(DatasetError, match="cannot read .* from the local mirror"):
        fetch("cmu142", data_dir=cache, base_url=mirror, progress=False)  # the wrong folder: its files are absent
    assert not (cache / "cmu142").exists()
