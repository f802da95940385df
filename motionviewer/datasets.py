"""Named public motion datasets, fetched on demand into a per-user cache.

``motionviewer data fetch bandai`` downloads the files of a dataset with :mod:`requests`, each
checked against the SHA-256 in :data:`DATASETS` (computed from the upstream bytes); afterwards the
clips open by name anywhere a file is taken: ``bandai:walk_old_001``, ``cmu142:142_08``.

Design choices
--------------
- **Where files go.** ``<root>/<dataset>/`` where ``<root>`` is, in order: the ``data_dir``
  argument, the ``MOTIONVIEWER_DATA_DIR`` environment variable, or the per-user cache folder of
  :func:`platformdirs.user_cache_path` (``~/.cache/motionviewer/datasets`` on Linux). A cache
  and not a data folder, because every file can be fetched again and verified by its hash.
- **Where files come from.** The pinned upstream commit (raw GitHub URLs), overridable per
  dataset by the ``base_url`` argument or ``MOTIONVIEWER_DATA_URL_<NAME>`` (e.g.
  ``MOTIONVIEWER_DATA_URL_BANDAI``): a mirror, or a local server in the tests.
- **Atomic, verified, resumable by file.** Each download streams to a temporary file in the
  dataset folder, hashed on the way, and only then is renamed into place; a wrong hash deletes the
  temporary file, so a corrupted download is never cached. A file already present with the right
  hash is not downloaded again, so an interrupted fetch resumes with the files still missing (the
  files are small, 0.2-3 MB; a partial file is not resumed).
- **Bounded.** The registry knows every file's size, so a download stops at the first byte
  beyond it (a lying Content-Length, an endless body, a gzip bomb), when the server stalls
  (:data:`STALL_SECONDS`) and at an overall deadline from the size; a FIFO or a link to a device
  in a cached file's place is replaced, never read. (pooch did none of this, hence our own loop.)
- **Licences travel with the data.** Each fetch writes ``LICENSE.txt`` and ``CITATION.txt`` into
  the dataset folder and logs them; ``motionviewer data fetch`` prints them.
- Opening a clip never downloads: a missing dataset is an error that says which command fetches
  it, so nothing reaches the network without the user asking.
"""

from __future__ import annotations

import logging
import os
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from motionviewer.core.errors import MotionViewerError

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    from motionviewer.core.motion import Motion

__all__ = [
    "Dataset", "DatasetError", "DATASETS", "data_root", "dataset_dir", "base_url_for", "fetch",
    "status", "is_fetched", "clip_path", "open_named", "parse_name",
]

log = logging.getLogger(__name__)

ENV_DIR = "MOTIONVIEWER_DATA_DIR"
ENV_URL_PREFIX = "MOTIONVIEWER_DATA_URL_"


class DatasetError(MotionViewerError):
    """A dataset is unknown, not fetched, corrupted, or could not be downloaded."""


@dataclass(frozen=True)
class Dataset:
    """A public dataset: where its files live upstream, their hashes, and its terms.

    Attributes
    ----------
    name : str
        Short name used in ``<name>:<clip>``.
    title : str
    base_url : str
        Upstream folder (ends with ``/``); a file's URL is ``base_url + file``.
    files : dict of str to (str, int)
        File name -> (SHA-256 hex digest, size in bytes).
    clips : dict of str to str
        Clip name -> file name.
    licence : str
        Short licence name (e.g. ``CC BY-NC 4.0``).
    licence_text : str
        Licence notice written to ``LICENSE.txt``.
    citation : str
        How to cite, written to ``CITATION.txt``.
    fps : float
    description : str
    """

    name: str
    title: str
    base_url: str
    files: dict
    clips: dict
    licence: str
    licence_text: str
    citation: str
    fps: float
    description: str = ""
    source: str = ""
    notes: dict = field(default_factory=dict)

    @property
    def n_bytes(self) -> int:
        return sum(size for _, size in self.files.values())

    @property
    def env_url(self) -> str:
        """Environment variable that overrides :attr:`base_url`."""
        return ENV_URL_PREFIX + re.sub(r"[^A-Z0-9]", "_", self.name.upper())


_BANDAI_FILES = {
    "dataset-1_walk_angry_001.bvh": ("80ad2b0e7656b1b8b0f2a679f9bca0886f521c54d97ae93092ef5a714ab88e17", 179511),
    "dataset-1_walk_happy_001.bvh": ("ac866d76d00134492e07583aaae68c2d42dd1b295ca57681c49b55848411815c", 266334),
    "dataset-1_walk_normal_001.bvh": ("5764cebc2fedabf287880a7f25cb06753e1679675a02a6f033998de041ba8032", 243939),
    "dataset-1_walk_not-confident_001.bvh": ("b769cbae08f9df6460f61974c9e0a84845b924fed875aa5da998d9ac1ea6527e", 595390),
    "dataset-1_walk_old_001.bvh": ("3dd66cfb32844d1d16f82256814ac7ac446c2824ccf3d7f7738c225fe767bde6", 354501),
    "dataset-1_walk_proud_001.bvh": ("9044301b145cf7c53d37d5f65f0377af78c4bf68c80f91c7afcf1ce9c87ffa0f", 409623),
    "dataset-1_walk_sad_001.bvh": ("df07e6355759a8dbf3260e4342ef306f6e3b76e80b36bd1b078c34583c3ac2f5", 427937),
    "dataset-1_walk_tired_001.bvh": ("c23ae74ce470c3588bd12232fdeae0c5001b736bdf1234c1873aec26723c40c1", 307518),
}
_CMU142_FILES = {
    "142_02.bvh": ("67fb0699a523640dd0a13f3fde767eba9ecc939cbb09d3572d227ec7393e6e45", 1787488),
    "142_08.bvh": ("4a8afcc58a0ac1526183a505af896daea2a522676055669fca12e97ed0e7d5e4", 2873298),
    "142_09.bvh": ("0dee12f066670dc2b45f16a19d56be711c8b84ed11222db50d2e97f19fc61c2e", 2535416),
}

DATASETS = {d.name: d for d in (
    Dataset(
        name="bandai",
        title="Bandai-Namco Research Motion Dataset 1: walks in eight styles",
        base_url=("https://raw.githubusercontent.com/BandaiNamcoResearchInc/Bandai-Namco-Research-Motiondataset/"
                  "74ead3ba1ae4696404e6086233779f60de8bf9ef/dataset/Bandai-Namco-Research-Motiondataset-1/data/"),
        files=_BANDAI_FILES,
        clips={f[len("dataset-1_"):-len(".bvh")]: f for f in _BANDAI_FILES},
        licence="CC BY-NC 4.0",
        licence_text=(
            "Bandai-Namco Research Motion Dataset 1\n"
            "(c) 2022 Bandai Namco Research Inc.\n\n"
            "Licensed under the Creative Commons Attribution-NonCommercial 4.0 International licence\n"
            "(CC BY-NC 4.0): you may share and adapt the material for non-commercial purposes, giving\n"
            "appropriate credit and indicating changes. Full legal code:\n"
            "https://creativecommons.org/licenses/by-nc/4.0/legalcode\n\n"
            "Upstream: https://github.com/BandaiNamcoResearchInc/Bandai-Namco-Research-Motiondataset\n"
            "(commit 74ead3ba1ae4696404e6086233779f60de8bf9ef, folder\n"
            "dataset/Bandai-Namco-Research-Motiondataset-1/data/); the files here are unchanged.\n"),
        citation=(
            "Kobayashi, M., Liao, C.-C., Inoue, K., Yojima, S., Takahashi, M.: Motion Capture Dataset\n"
            "for Practical Use of AI-based Motion Editing and Stylization. arXiv:2306.08861, 2023.\n"),
        fps=30.0,
        description="8 walks (normal, happy, sad, angry, old, proud, tired, not-confident), 22-joint BVH, centimetres, 143-481 frames",
        source="https://github.com/BandaiNamcoResearchInc/Bandai-Namco-Research-Motiondataset",
    ),
    Dataset(
        name="cmu142",
        title="CMU Graphics Lab Motion Capture Database, subject 142 \"Stylized Walks\" (BVH)",
        base_url=("https://raw.githubusercontent.com/svdhcn/Style_Learning/"
                  "d69de4194358c56781e239659d37ea672961e3d7/two_cmu_retargeted/"),
        files=_CMU142_FILES,
        clips={f[:-len(".bvh")]: f for f in _CMU142_FILES},
        licence="CMU terms (free to use, not to resell)",
        licence_text=(
            "CMU Graphics Lab Motion Capture Database, http://mocap.cs.cmu.edu/\n\n"
            "Terms of use (from the database's site): the motion capture data may be copied, modified\n"
            "and redistributed, including in commercial products, but the data itself may not be sold\n"
            "or resold as motion data. See http://mocap.cs.cmu.edu/faqs.php\n\n"
            "These files are BVH conversions of subject 142's trials, retargeted to the common CMU\n"
            "skeleton, from https://github.com/svdhcn/Style_Learning (commit\n"
            "d69de4194358c56781e239659d37ea672961e3d7, folder two_cmu_retargeted/); unchanged here.\n"),
        citation=(
            "The data used in this project was obtained from mocap.cs.cmu.edu.\n"
            "The database was created with funding from NSF EIA-0196217.\n"),
        fps=120.0,
        description="142_02 clumsy, 142_08 happy (the neutral walk in work from the paper's group), 142_09 joy; 31-joint BVH, 1882-3033 frames",
        source="http://mocap.cs.cmu.edu/",
        notes={"142_02": "clumsy", "142_08": "happy", "142_09": "joy"},
    ),
)}


def _dataset(name) -> Dataset:
    key = str(name).strip().lower()
    if key not in DATASETS:
        raise DatasetError(f"unknown dataset {name!r}; the datasets are {', '.join(DATASETS)}")
    return DATASETS[key]


def data_root(data_dir: str | os.PathLike[str] | None = None) -> Path:
    """Folder holding one sub-folder per dataset.

    Parameters
    ----------
    data_dir : path, optional
        Overrides ``MOTIONVIEWER_DATA_DIR`` and the per-user cache folder.
    """
    if data_dir is not None:
        return _expand(data_dir, "--dir")
    env = os.environ.get(ENV_DIR)
    if env:
        return _expand(env, ENV_DIR)
    import platformdirs

    return platformdirs.user_cache_path("motionviewer") / "datasets"


def _expand(path, what) -> Path:
    try:
        return Path(path).expanduser()
    except RuntimeError:  # ~nosuchuser/x
        raise MotionViewerError(f"{what}={path}: no such user's home folder") from None


def dataset_dir(name: str, data_dir: str | os.PathLike[str] | None = None) -> Path:
    """Folder of dataset ``name`` (it may not exist yet)."""
    return data_root(data_dir) / _dataset(name).name


def base_url_for(name: str, base_url: str | None = None) -> str:
    """Where the files of ``name`` are downloaded from: ``base_url``, else the dataset's
    ``MOTIONVIEWER_DATA_URL_<NAME>`` variable, else the pinned upstream folder."""
    ds = _dataset(name)
    url = base_url or os.environ.get(ds.env_url) or ds.base_url
    return url if url.endswith("/") else url + "/"


def _file_sha256(path, size=None):
    """SHA-256 of a cached file, or ``None`` when it is not a regular file (of ``size`` bytes):
    a FIFO or a link to ``/dev/zero`` in its place must not block or spin the check."""
    import hashlib
    import stat

    try:
        st = os.stat(path)
    except OSError:
        return None
    if not stat.S_ISREG(st.st_mode) or (size is not None and st.st_size != size):
        return None
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def status(name: str, data_dir: str | os.PathLike[str] | None = None, verify: bool = False) -> dict[str, Any]:
    """What of dataset ``name`` is on this machine.

    Parameters
    ----------
    verify : bool
        Also check each present file's SHA-256 (reads every byte); otherwise size only.

    Returns
    -------
    dict
        ``path`` (str), ``present`` (list of file names that are there and look right),
        ``missing`` (list), ``bad`` (list: wrong size or hash), ``fetched`` (bool: all present).
    """
    ds = _dataset(name)
    folder = dataset_dir(name, data_dir)
    present, missing, bad = [], [], []
    for fname, (sha, size) in ds.files.items():
        path = folder / fname
        if not path.is_file():
            missing.append(fname)
        elif path.stat().st_size != size or (verify and _file_sha256(path, size) != sha):
            bad.append(fname)
        else:
            present.append(fname)
    return {"name": ds.name, "path": str(folder), "present": present, "missing": missing, "bad": bad,
            "fetched": not missing and not bad}


def is_fetched(name: str, data_dir: str | os.PathLike[str] | None = None) -> bool:
    """True when every file of ``name`` is in its folder with the right size."""
    return status(name, data_dir)["fetched"]


def _write_notices(ds: Dataset, folder: Path):
    from motionviewer.core.io.atomic import atomic_write_text

    atomic_write_text(folder / "LICENSE.txt", f"{ds.title}\nLicence: {ds.licence}\n\n{ds.licence_text}")
    atomic_write_text(folder / "CITATION.txt", f"{ds.title}\n\nPlease cite:\n{ds.citation}")


#: no byte for this long from the server ends a download
STALL_SECONDS = 30.0
#: a file's download must end within this, plus a second per 20 kB of its size (a server that
#: trickles one byte a second never stalls)
DEADLINE_SECONDS = 60.0
DEADLINE_BYTES_PER_SECOND = 20_000


def fetch(name: str, *, data_dir: str | os.PathLike[str] | None = None, base_url: str | None = None,
          progress: bool = True, timeout: float = STALL_SECONDS, deadline: float | None = None) -> Path:
    """Download every file of dataset ``name`` that is not yet in the cache, verifying each.

    Each file is streamed into a temporary file beside its target while its SHA-256 is computed;
    the download stops (and nothing is kept) when the server sends no byte for ``timeout``
    seconds, when ``deadline`` passes, or as soon as it sends more bytes than the registry's
    size for the file (a wrong Content-Length, an endless body or a compression bomb cannot fill
    the disk). Only a complete file with the right hash replaces the target, so an interrupted
    fetch (SIGTERM, Ctrl-C) leaves nothing behind, and a folder this fetch created is removed
    again when nothing could be downloaded.

    Parameters
    ----------
    name : str
        A key of :data:`DATASETS`.
    data_dir : path, optional
        Root folder (see :func:`data_root`).
    base_url : str, optional
        Download from here instead (see :func:`base_url_for`).
    progress : bool
        Show a tqdm progress bar per file on stderr.
    timeout : float
        Stall timeout: seconds without a byte from the server (connecting included).
    deadline : float, optional
        Seconds each file may take in all; by default :data:`DEADLINE_SECONDS` plus a second per
        :data:`DEADLINE_BYTES_PER_SECOND` bytes of it.

    Returns
    -------
    Path
        The dataset's folder, holding the files, ``LICENSE.txt`` and ``CITATION.txt``.

    Raises
    ------
    DatasetError
        One line: the machine is offline or the server unreachable, the server answered with an
        error, stalled, was too slow or sent too much, a download's hash did not match (the file
        is not kept), or the folder cannot be written.
    """
    ds = _dataset(name)
    folder = dataset_dir(name, data_dir)
    url = base_url_for(name, base_url)
    created = not folder.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DatasetError(f"cannot create the data folder {folder}: {exc.strerror or exc}") from None
    log.info("%s: %s, licence %s", ds.name, ds.title, ds.licence)
    try:
        for fname, (sha, size) in ds.files.items():
            if _file_sha256(folder / fname, size) != sha:
                _download(ds, fname, url, folder, progress, timeout, deadline)
    except BaseException:
        if created:
            _remove_if_empty(folder)
        raise
    _write_notices(ds, folder)
    log.info("%s: %d files in %s", ds.name, len(ds.files), folder)
    return folder


def _remove_if_empty(folder):
    import contextlib

    with contextlib.suppress(OSError):
        folder.rmdir()  # fails (and is left) when anything is in it
    with contextlib.suppress(OSError):
        folder.parent.rmdir()


def _download(ds, fname, url, folder, progress, timeout, deadline):
    """Stream one file into place (see :func:`fetch`)."""
    import hashlib

    import requests
    import urllib3

    from motionviewer.core.io.atomic import atomic_path

    sha, size = ds.files[fname]
    if deadline is None:
        deadline = DEADLINE_SECONDS + size / DEADLINE_BYTES_PER_SECOND
    log.info("%s: downloading %s", ds.name, fname)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(desc=fname, total=size, unit="B", unit_scale=True, ncols=100, leave=True)
    ok = False
    try:
        with atomic_path(folder / fname) as tmp:
            h = hashlib.sha256()
            with open(tmp, "wb") as out:
                for block in _stream(ds, fname, url + fname, size, timeout, deadline):
                    h.update(block)
                    out.write(block)
                    if bar is not None:
                        bar.update(len(block))
            if h.hexdigest() != sha:
                raise DatasetError(f"{fname} of {ds.name} from {url} does not match its SHA-256 "
                                   "(corrupted download or a changed upstream file); it was not kept")
        ok = True
    except requests.exceptions.HTTPError as exc:
        code = getattr(exc.response, "status_code", "?")
        raise DatasetError(f"cannot download {fname} of {ds.name}: the server answered HTTP {code} "
                           f"for {url}{fname}") from None
    except requests.exceptions.ConnectionError as exc:
        stalled = "timed out" in str(exc).lower() or "timeout" in type(exc).__name__.lower()
        raise DatasetError((f"{fname} of {ds.name}: the server sent nothing for {timeout:g} s; nothing was kept"
                            if stalled else f"cannot reach {url} to download {ds.name} (offline, or the server is "
                            f"down?): {type(exc).__name__}")) from None
    except (requests.exceptions.Timeout, urllib3.exceptions.ReadTimeoutError):  # urllib3: from r.raw.read
        raise DatasetError(f"{fname} of {ds.name}: the server sent nothing for {timeout:g} s; nothing was kept") from None
    except (requests.exceptions.RequestException, urllib3.exceptions.HTTPError) as exc:
        raise DatasetError(f"cannot download {fname} of {ds.name}: {type(exc).__name__}: "
                           f"{(str(exc).splitlines() or [''])[0][:160]}") from None
    except OSError as exc:
        raise DatasetError(f"cannot write {folder / fname}: {exc.strerror or exc}") from None
    finally:
        if bar is not None:
            bar.leave = ok  # a failed file's bar goes; the error line says what happened
            bar.close()


def _stream(ds, fname, url, size, timeout, deadline):
    """Blocks of the (decoded) body of ``url``, refusing more than ``size`` bytes, a stall of
    ``timeout`` seconds and a download longer than ``deadline`` seconds."""
    import time
    import zlib

    import requests

    if url.lower().startswith("file:"):  # a local mirror (--url file:///dir/): no HTTP server needed
        yield from _stream_file(ds, fname, url, size)
        return
    start = time.monotonic()
    # identity: the registry's size is the file's, and a compressed body could inflate without bound
    with requests.get(url, stream=True, timeout=(timeout, timeout), headers={"Accept-Encoding": "identity"}) as r:
        r.raise_for_status()
        declared = r.headers.get("Content-Length")
        encoding = r.headers.get("Content-Encoding", "identity").lower()
        if declared is not None and encoding == "identity" and declared.isdigit() and int(declared) != size:
            raise DatasetError(f"{fname} of {ds.name}: the server announces {int(declared):,} bytes, the registry "
                               f"{size:,}; nothing was downloaded")
        if encoding not in ("identity", "gzip", "deflate"):
            raise DatasetError(f"{fname} of {ds.name}: the server sent it {encoding}-encoded; nothing was kept")
        inflate = None if encoding == "identity" else zlib.decompressobj(31 if encoding == "gzip" else 15)
        got = 0
        while True:
            # read1: what has arrived (read(n) waits for all n bytes, so a trickle never reaches
            # the deadline check)
            raw = r.raw.read1(1 << 16, decode_content=False)
            if not raw:
                break
            block = raw if inflate is None else inflate.decompress(raw, size + 1 - got)
            got += len(block)
            if got > size or (inflate is not None and inflate.unconsumed_tail):
                raise DatasetError(f"{fname} of {ds.name}: the server sent more than the {size:,} bytes the registry "
                                   "gives for it; nothing was kept")
            if time.monotonic() - start > deadline:
                raise DatasetError(f"{fname} of {ds.name}: {got:,} of {size:,} bytes after {deadline:g} s "
                                   "(the server is too slow); nothing was kept")
            yield block


def _stream_file(ds, fname, url, size):
    """Blocks of a ``file:`` URL's file, refusing more than ``size`` bytes (requests has no
    ``file:`` adapter: it raised InvalidSchema). The hash is checked by the caller, as for HTTP."""
    import stat
    from urllib.parse import unquote, urlparse
    from urllib.request import url2pathname

    parts = urlparse(url)
    if parts.netloc not in ("", "localhost"):
        raise DatasetError(f"{url}: a file: URL names a local path (file:///dir/), not the host {parts.netloc!r}")
    path = url2pathname(unquote(parts.path))
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):  # a FIFO would block the open, /dev/zero never end
            raise DatasetError(f"{fname} of {ds.name}: {path} is not a regular file")
        fh = open(path, "rb")
    except OSError as exc:
        raise DatasetError(f"cannot read {fname} of {ds.name} from the local mirror {path}: "
                           f"{exc.strerror or exc}") from None
    with fh:
        got = 0
        while block := fh.read(1 << 16):
            got += len(block)
            if got > size:
                raise DatasetError(f"{fname} of {ds.name}: {path} is larger than the {size:,} bytes the registry "
                                   "gives for it; nothing was kept")
            yield block


def parse_name(spec: str) -> tuple[Dataset, str]:
    """Split ``"<dataset>:<clip>"`` into the :class:`Dataset` and the clip name.

    Raises
    ------
    DatasetError
        For an unknown dataset (listing the datasets) or clip (listing its clips).
    """
    text = str(spec).strip()
    name, sep, clip = text.partition(":")
    if not sep or not clip.strip():
        raise DatasetError(f"{spec!r} is not a dataset clip name; write <dataset>:<clip>, e.g. "
                           "bandai:walk_old_001 (datasets: " + ", ".join(DATASETS) + ")")
    ds = _dataset(name)
    clip = clip.strip()
    if clip not in ds.clips:
        # also accept the file name itself
        by_file = {f: c for c, f in ds.clips.items()}
        if clip in by_file:
            clip = by_file[clip]
        elif clip + ".bvh" in by_file:
            clip = by_file[clip + ".bvh"]
        else:
            raise DatasetError(f"{ds.name} has no clip {clip!r}; its clips are {', '.join(ds.clips)}")
    return ds, clip


def clip_path(spec: str, data_dir: str | os.PathLike[str] | None = None, verify: bool = True) -> Path:
    """Path of a fetched clip.

    Parameters
    ----------
    spec : str
        ``<dataset>:<clip>``.
    verify : bool
        Check the file's SHA-256 (a few milliseconds per megabyte).

    Raises
    ------
    DatasetError
        Unknown name, not fetched (saying which command fetches it), or a file that does not
        match its hash.
    """
    ds, clip = parse_name(spec)
    fname = ds.clips[clip]
    path = dataset_dir(ds.name, data_dir) / fname
    if not path.is_file():
        mb = ds.n_bytes / 1e6
        raise DatasetError(
            f"{ds.name}:{clip} is not on this machine; run `motionviewer data fetch {ds.name}` "
            f"({len(ds.files)} files, {mb:.1f} MB, licence {ds.licence}) - looked in {path.parent}")
    if verify and _file_sha256(path) != ds.files[fname][0]:
        raise DatasetError(f"{path} does not match its SHA-256 (changed or corrupted); run "
                           f"`motionviewer data fetch {ds.name}` to download it again")
    return path


def open_named(spec: str, data_dir: str | os.PathLike[str] | None = None) -> Motion:
    """Open a fetched dataset clip by name.

    Parameters
    ----------
    spec : str
        ``<dataset>:<clip>``, e.g. ``bandai:walk_old_001`` or ``cmu142:142_08``.
    data_dir : path, optional
        Root folder (see :func:`data_root`).

    Returns
    -------
    Motion
        As :func:`motionviewer.core.io.load_motion` reads the file, named ``<dataset>:<clip>``;
        ``meta`` adds ``dataset``, ``clip``, ``licence`` and ``path``.

    Raises
    ------
    DatasetError
        See :func:`clip_path`; format errors of the file as ``MotionFormatError``.
    """
    from motionviewer.core.io import load_motion

    ds, clip = parse_name(spec)
    path = clip_path(f"{ds.name}:{clip}", data_dir)
    motion = load_motion(path)
    meta = dict(motion.meta)
    meta.update({"dataset": ds.name, "clip": clip, "licence": ds.licence, "path": str(path)})
    name = f"{ds.name}:{clip}"
    return replace(motion, name=name, source=name, meta=meta)
