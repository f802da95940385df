"""Video export: skeletons side by side, rendered off-screen, encoded to MP4 or GIF.

One function does the work, :func:`write_video`; :func:`synthesis_video` is the usual call (clip
A, clip B in A's timing, and the synthesised result, with a caption of the parameters), and
:func:`sweep_video` puts one clip per parameter value one after another into one file.

Rendering goes through :class:`motionviewer.render.Scene`, the same scene code the viewer's
viewports use, so a skeleton looks the same everywhere.

Design choices, and why:

* **Atomic**: frames go to a temporary file beside the target (``.<name>.<random>.part.mp4``),
  renamed over the target only when the encoder has finished; an error or a cancel removes it,
  so an existing video is never half overwritten.
* **Progress and cancel**: ``progress(done, total)`` is called after every frame and before the
  first; returning ``False`` cancels (:class:`ExportCancelled`), anything else (``None``, ``True``)
  goes on. The command line shows it as a tqdm bar, the viewer as a cancellable progress dialog.
* **Timing**: the output rate ``fps`` resamples the first clip's timeline (frame ``i`` of the video
  shows time ``i / fps``; every clip is posed at that time, see
  :func:`motionviewer.render.frame_indices`), so a 120 fps clip makes a 30 fps video of the same
  duration.
* **MP4**: H.264 (``libx264``, ``yuv420p`` so every player shows it, CRF 20); the encoder needs an
  even width and height, so odd sizes are refused with a message rather than silently rescaled.
* **GIF**: written with Pillow on one palette made from the first frame (the scene has few
  colours; one palette keeps the floor from flickering between frames). GIF stores delays in
  hundredths of a second, so 30 fps plays at 1/0.03 = 33.3 fps in most viewers.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from motionviewer.core.errors import MotionViewerError, ParameterError

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    from motionviewer.core.motion import Motion
    from motionviewer.core.pipeline import Result
    from motionviewer.params import Params

__all__ = ["write_video", "check_output", "synthesis_video", "sweep_video", "ExportCancelled", "VIDEO_SUFFIXES",
           "parse_size", "params_caption", "video_frame_indices", "caption_font_size"]

log = logging.getLogger(__name__)

VIDEO_SUFFIXES = (".mp4", ".gif")
#: frames of the longest video write_video makes (a guard against a mistyped --frames/--fps)
MAX_FRAMES = 100_000
#: a GIF is encoded from all its frames at once (one byte a pixel); more pixels than this and the
#: export is refused with a pointer to MP4, which streams
MAX_GIF_PIXELS = 400_000_000


class ExportCancelled(MotionViewerError):
    """The progress callback asked to stop; no file was written."""


def parse_size(text: str) -> tuple[int, int]:
    """``"960x360"`` -> ``(960, 360)``.

    Raises
    ------
    ParameterError
        Unless it is two whole numbers 16..8192 joined by ``x``.
    """
    s = str(text).lower().replace(" ", "")
    parts = s.split("x")
    try:
        if len(parts) != 2:
            raise ValueError
        w, h = int(parts[0]), int(parts[1])
    except ValueError:
        raise ParameterError(f"size must be WIDTHxHEIGHT in pixels, e.g. 960x360, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise ParameterError(f"size must be 16..8192 pixels each way, got {w}x{h}")
    return w, h


def params_caption(params: Params) -> str:
    """One line naming the parameters that shaped a result, e.g. ``blend alpha=0.5 k=4 f=0.4 m=7 difference``
    (the feet named where they are not the default, planted; the carried basic motions where not all)."""
    p = params
    head = f"{p.mode} alpha={p.alpha:g}"
    if p.mode == "exchange":
        head += f" level={p.level}"
    tail = f" k={p.k} f={p.f:g}" + (f" m={p.levels}" if p.levels != 1 else "")
    if p.reading != "consistent":
        tail += f" {p.reading}"
    # every output names the form of the result and what was done to the feet
    tail += f" {getattr(p, 'synthesis', 'paper')}" + ("" if getattr(p, "feet", "off") == "lock" else f" feet={p.feet}")
    if getattr(p, "carry", "all") != "all" and p.mode == "blend":
        tail += f" carry={p.carry}"
    return head + tail


def caption_font_size(size: tuple[int, int], segments: Sequence[tuple[Sequence[Motion], Sequence[str] | None]]) -> int:
    """Caption size that fits the longest caption line in one panel's width.

    Parameters
    ----------
    size : (int, int)
        The video's width and height in pixels.
    segments : sequence of (motions, captions)
        The scenes (captions None: the motions' names).

    Returns
    -------
    int
        From 8 to 20: the panel width over 18 (the old rule), smaller where the longest line at
        about 0.5 font units per character (pyvista's text) would run past the panel (an
        exchange caption, ``exchange alpha=0.5 level=1 k=10 ...``, was cut off at 1280 pixels).
    """
    per_panel = size[0] / max(len(ms) for ms, _ in segments)
    lines = [line for ms, cs in segments for c in (cs if cs is not None else [m.name for m in ms])
             for line in str(c).splitlines()]
    longest = max((len(line) for line in lines), default=1)
    fit = 0.92 * per_panel / (0.52 * max(longest, 1))  # measured 0.49 per character; a margin
    return int(np.clip(min(per_panel / 18, fit), 8, 20))


def video_frame_indices(motion: Motion, fps: float | None = None, n_frames: int | None = None) -> np.ndarray:
    """Frames of ``motion`` (the scene's clock) shown by each video frame.

    Parameters
    ----------
    motion : Motion
        The first clip of the scene.
    fps : float, optional
        Output rate (default the clip's own).
    n_frames : int, optional
        Cap on the number of video frames (default: the whole clip).

    Returns
    -------
    ndarray of int, shape (n_video_frames,)
    """
    fps = motion.fps if fps is None else float(fps)
    total = int(np.floor(motion.duration * fps + 1e-9)) + 1
    if n_frames is not None:
        total = min(total, int(n_frames))
    return np.minimum(np.round(np.arange(total) * motion.fps / fps).astype(int), motion.n_frames - 1)


def check_output(path: str | os.PathLike[str], size: tuple[int, int], fps: float | None,
                 frames: int | None) -> tuple[str, str, tuple[int, int]]:
    """Fail early on a video that cannot be written: suffix, folder, size, fps and frame count.

    Returns
    -------
    (str, str, (int, int))
        The path, its suffix and the size.

    Raises
    ------
    ParameterError, MotionViewerError
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in VIDEO_SUFFIXES:
        raise ParameterError(f"{path}: video must be .mp4 or .gif, got {ext or '(no suffix)'!r}")
    if os.path.isdir(path):
        raise ParameterError(f"{path}: is a directory")
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise MotionViewerError(f"{path}: folder {folder} does not exist")
    w, h = (int(v) for v in size)
    if ext == ".mp4" and (w % 2 or h % 2):
        raise ParameterError(f"MP4 (H.264) needs an even width and height, got {w}x{h}")
    if fps is not None and not (np.isfinite(fps) and 1 <= fps <= 120):
        raise ParameterError(f"fps must be in [1, 120], got {fps!r}")
    if frames is not None and not (isinstance(frames, (int, np.integer)) and 1 <= frames <= MAX_FRAMES):
        raise ParameterError(f"frames must be a whole number in [1, {MAX_FRAMES}], got {frames!r}")
    return path, ext, (w, h)


class _Mp4:
    def __init__(self, path, fps, size):
        import imageio.v2 as iio

        self._w = iio.get_writer(path, format="FFMPEG", mode="I", fps=float(fps), codec="libx264",
                                 pixelformat="yuv420p", macro_block_size=1, quality=None,
                                 output_params=["-crf", "20", "-preset", "veryfast"], ffmpeg_log_level="error")

    def add(self, rgb):
        self._w.append_data(rgb)

    def close(self):
        self._w.close()

    abort = close  # ffmpeg must be stopped either way; the partial file is removed by the caller


class _Gif:
    def __init__(self, path, fps, size):
        self.path = path
        self.duration_ms = int(round(1000.0 / fps))
        self.frames = []
        self.palette = None

    def add(self, rgb):
        from PIL import Image

        img = Image.fromarray(rgb)
        if self.palette is None:
            self.palette = img.quantize(colors=255, method=Image.Quantize.MEDIANCUT)
        self.frames.append(img.quantize(palette=self.palette, dither=Image.Dither.NONE))

    def close(self):
        if not self.frames:
            return
        first, rest = self.frames[0], self.frames[1:]
        first.save(self.path, format="GIF", save_all=True, append_images=rest, duration=self.duration_ms,
                   loop=0, optimize=False, disposal=1)
        self.frames = []

    def abort(self):
        self.frames = []  # nothing to encode for a cancelled export


def write_video(path: str | os.PathLike[str], motions: Sequence[Motion] | None,
                captions: Sequence[str] | None = None, *,
                size: tuple[int, int] = (1280, 480), fps: float | None = None, frames: int | None = None,
                progress: Callable[[int, int], object] | None = None,
                segments: Sequence[tuple[Sequence[Motion], Sequence[str] | None]] | None = None, trails: bool = True,
                font_size: int | None = None) -> dict[str, Any]:
    """Render ``motions`` side by side and encode them to ``path`` (MP4 or GIF).

    Parameters
    ----------
    path : str or os.PathLike
        ``.mp4`` or ``.gif``.
    motions : sequence of Motion
        1 to 6 clips; the first one's timeline is the video's.
    captions : sequence of str, optional
        One per clip (default: their names); may hold several lines.
    size : (int, int)
        Width and height of the video in pixels (even for MP4).
    fps : float, optional
        Output frames per second in [1, 120] (default: the first clip's).
    frames : int, optional
        Stop after this many video frames (default: the whole clip).
    progress : callable(done, total) -> bool or None, optional
        Called before the first frame and after each; ``False`` cancels.
    segments : sequence of (motions, captions), optional
        Instead of ``motions``/``captions``: several scenes played one after another in one file
        (a parameter sweep). ``frames`` then caps each segment.
    trails : bool
        Draw the ankles' trails.
    font_size : int, optional
        Caption size (default :func:`caption_font_size`: scaled to one panel's width and to the
        longest caption line).

    Returns
    -------
    dict
        ``path``, ``n_frames``, ``fps``, ``size`` (w, h), ``render_ms`` and ``encode_ms``
        (per frame, medians).

    Raises
    ------
    ParameterError
        For a bad suffix, size, fps or frame count.
    ExportCancelled
        When ``progress`` returned ``False`` (nothing is left on disk).
    """
    import time

    from motionviewer.core.io.atomic import atomic_path

    path, ext, size = check_output(path, size, fps, frames)
    if segments is None:
        segments = [(list(motions or ()), captions)]  # none: refused below
    segments = [(list(ms), None if cs is None else list(cs)) for ms, cs in segments]
    if not segments or any(not ms for ms, _ in segments):
        raise ParameterError("nothing to render: give at least one motion")
    out_fps = float(fps) if fps is not None else float(segments[0][0][0].fps)
    if font_size is None:
        font_size = caption_font_size(size, segments)
    plans = [video_frame_indices(ms[0], out_fps, frames) for ms, _ in segments]
    total = int(sum(len(p) for p in plans))
    if total > MAX_FRAMES:
        raise ParameterError(f"the video would have {total} frames; at most {MAX_FRAMES}")
    if ext == ".gif" and total * size[0] * size[1] > MAX_GIF_PIXELS:
        raise ParameterError(
            f"a GIF of {total} frames at {size[0]}x{size[1]} would need {total * size[0] * size[1] / 1e6:.0f} MB "
            f"to encode (at most {MAX_GIF_PIXELS / 1e6:.0f}); write an .mp4, or lower --size, --fps or --frames")
    done = 0
    render_ms, encode_ms = [], []

    def report():
        if progress is not None and progress(done, total) is False:
            raise ExportCancelled(f"{path}: video export cancelled after {done} of {total} frames; nothing written")

    report()
    with atomic_path(path) as tmp:
        writer = (_Mp4 if ext == ".mp4" else _Gif)(tmp, out_fps, size)
        scene = None
        try:
            for (ms, cs), plan in zip(segments, plans):
                scene = _scene_for(scene, ms, cs, size, trails, font_size)
                for f in plan:
                    t0 = time.perf_counter()
                    rgb = scene.render(int(f))
                    t1 = time.perf_counter()
                    writer.add(rgb)
                    render_ms.append((t1 - t0) * 1e3)
                    encode_ms.append((time.perf_counter() - t1) * 1e3)
                    done += 1
                    report()
        except BaseException:
            writer.abort()
            raise
        else:
            writer.close()
        finally:
            if scene is not None:
                scene.close()
    log.info("wrote %s: %d frames at %g fps, %dx%d", path, total, out_fps, *size)
    return {"path": path, "n_frames": total, "fps": out_fps, "size": list(size),
            "render_ms": float(np.median(render_ms)), "encode_ms": float(np.median(encode_ms))}


def _scene_for(scene, motions, captions, size, trails, font_size):
    """A Scene showing ``motions``: the previous one re-used when it has as many columns (a sweep's
    segments share one plotter, as opening one costs about a second), else a new one."""
    from motionviewer.render import Scene

    if scene is not None and len(scene.stages) == len(motions):
        captions = [m.name for m in motions] if captions is None else captions
        for stage, m, c in zip(scene.stages, motions, captions):
            stage.set_motion(m, caption=c)
        scene.motions = list(motions)
        return scene
    if scene is not None:
        scene.close()
    return Scene(motions, captions, size, trails=trails, font_size=font_size)


def short_names(a: str, b: str) -> tuple:
    """Two clip names without the prefix they share (``dataset-1_walk_normal_001`` and
    ``dataset-1_walk_old_001`` -> ``normal_001``, ``old_001``), so captions fit a panel."""
    prefix = os.path.commonprefix([a, b])
    cut = max(prefix.rfind("_"), prefix.rfind("-")) + 1 if len(prefix) > 3 else 0
    return (a[cut:] or a, b[cut:] or b)


def synthesis_panels(result: Result, *, b_timing: str = "warped") -> tuple[list[Motion], list[str]]:
    """The three clips of a synthesis video and their captions.

    Parameters
    ----------
    result : motionviewer.core.pipeline.Result
    b_timing : {"warped", "own"}
        Show B in A's timing (DTW-warped onto A's frames and path: the three skeletons step
        together, which is what makes the style difference visible) or in its own.

    Returns
    -------
    (list of Motion, list of str)
    """
    prep = result.prepared
    if b_timing not in ("warped", "own"):
        raise ParameterError(f"b_timing must be 'warped' or 'own', got {b_timing!r}")
    b = prep.b_warped if b_timing == "warped" else prep.b
    m = result.metrics
    name_a, name_b = short_names(prep.a.name, prep.b.name)
    captions = [
        f"A: {name_a}",
        f"B: {name_b}" + ("\n(in A's timing)" if b_timing == "warped" else ""),
        f"synthesised\n{params_caption(result.params)}\n{_distances(m)}",
    ]
    return [prep.a, b, result.motion], captions


def _distances(m) -> str:
    """What a caption says of a result: how far it is from A and from B (A's reconstruction error
    does not change with alpha, so it is not what a viewer of the result should read)."""
    return f"{m['distance_to_a_mm']:.0f} mm from A, {m['distance_to_b_mm']:.0f} mm from B"


def synthesis_video(path: str | os.PathLike[str], result: Result, *, b_timing: str = "warped",
                    **kwargs: Any) -> dict[str, Any]:
    """:func:`write_video` of A, B and the synthesised clip of ``result`` (a pipeline Result)."""
    motions, captions = synthesis_panels(result, b_timing=b_timing)
    return write_video(path, motions, captions, **kwargs)


def sweep_video(path: str | os.PathLike[str], results: Sequence[Result], param: str, **kwargs: Any) -> dict[str, Any]:
    """One segment per result of a parameter sweep, each captioned with the swept value.

    Parameters
    ----------
    results : sequence of pipeline Result
    param : str
        The swept parameter's name (shown first in each caption).
    **kwargs
        Passed to :func:`write_video` (``frames`` caps each segment).
    """
    segments = []
    for r in results:
        motions, captions = synthesis_panels(r)
        m = r.metrics
        captions[2] = (f"{param} = {getattr(r.params, param):g}\n{params_caption(r.params)}\n{_distances(m)}")
        segments.append((motions, captions))
    return write_video(path, None, segments=segments, **kwargs)
