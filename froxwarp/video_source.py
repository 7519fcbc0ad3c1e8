"""Frames of a light-field video and the windows they are cut into (below the pipeline and the stager).

A :class:`VideoSource` hands out frames of a light-field video: from a file or folder (froxwarp's EXR layout, a
capture folder — e.g. a Blender EXR sequence with its ``cameras.json`` — a ``.lightfield`` file, foreign EXR views
with a camera-array JSON; each read frame range by frame range, see :func:`froxwarp.io.load_lightfield_any`), from
a :class:`~froxwarp.lightfield.LightField` in memory, or from an iterator of frames (a renderer, a camera driver).
:func:`window_ranges` / :func:`windows` / :func:`window_parts` cut it into windows of ``window`` frames every
``step`` frames. :mod:`froxwarp.video` runs the pipeline over them; :mod:`froxwarp.streaming` stages them.
"""

from __future__ import annotations

import collections
import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from .cameras import CameraArray
from .lightfield import LightField

__all__ = ["VideoSource", "open_video", "window_parts", "window_ranges", "windows"]


class VideoSource:
    """Frames of a light-field video (build one with :func:`open_video`).

    Attributes:
        cameras: the capture array; num_frames: frames available (None: an iterator of unknown length);
        name: a label. ``read(frames)`` returns the frames ``frames`` (a step-1 range of recording frames) as
        a light field; an iterator source reads forward only.
    """

    def __init__(self, read: Callable[[range], LightField], *, cameras: CameraArray, num_frames: int | None,
                 name: str = "", sequential: bool = False,
                 read_parts: Callable[[range], list[LightField]] | None = None):
        self._read = read
        self._read_parts = read_parts
        self.cameras = cameras
        self.num_frames = num_frames
        self.name = name
        self.sequential = sequential

    def read(self, frames: range) -> LightField:
        self._check(frames)
        return self._read(frames)

    def read_parts(self, frames: range) -> list[LightField]:
        """The frames ``frames`` as consecutive light fields that together hold them (an iterator source's
        frames as they came, without joining them: a stager copies them straight into its slot)."""
        self._check(frames)
        return self._read_parts(frames) if self._read_parts is not None else [self._read(frames)]

    def _check(self, frames: range) -> None:
        if self.num_frames is not None and not (0 <= frames.start < frames.stop <= self.num_frames):
            raise IndexError(f"{self.name or 'video'}: frames {frames.start}..{frames.stop - 1} outside the "
                             f"{self.num_frames} frame(s)")

    def __repr__(self) -> str:
        n = "?" if self.num_frames is None else self.num_frames
        return f"VideoSource({self.name!r}, {n} frame(s), {self.cameras.rows}x{self.cameras.cols} cameras)"


def open_video(source: str | os.PathLike | LightField | Iterable[LightField], *,
               cameras: str | os.PathLike | None = None, num_frames: int | None = None,
               **read_options: Any) -> VideoSource:
    """A :class:`VideoSource` for ``source``.

    Args:
        source: a path (any layout :func:`froxwarp.io.load_lightfield_any` reads; only the frames of a window are
            read at a time), a :class:`LightField` (windows are views of its arrays), or an iterable of
            one-frame light fields in recording order (each ``first_frame`` must follow the last; e.g. a
            renderer's output), read forward as the windows need them.
        cameras: with a folder of foreign EXR views, the camera-array JSON (as ``load_lightfield_any``).
        num_frames: with an iterable, its length if known (else windows run until it ends).
        read_options: ``frame_rate``, ``depth_channel``, ``background_depth`` of ``load_lightfield_any``.
    """
    if isinstance(source, LightField):
        lf = source

        def read_memory(frames: range) -> LightField:
            return lf.frames(slice(frames.start - lf.first_frame, frames.stop - lf.first_frame))

        if lf.first_frame != 0:
            raise ValueError(f"open_video: the light field starts at frame {lf.first_frame}; pass a whole recording")
        return VideoSource(read_memory, cameras=lf.cameras, num_frames=lf.num_frames, name=lf.name)
    if isinstance(source, (str, os.PathLike)):
        from .io import lightfield_frame_count_any, load_lightfield_any

        path = Path(source)
        total = lightfield_frame_count_any(path, cameras=cameras)
        first = load_lightfield_any(path, cameras=cameras, frames=range(0, 1), **read_options)

        def read_path(frames: range) -> LightField:
            return load_lightfield_any(path, cameras=cameras, frames=frames, **read_options)

        return VideoSource(read_path, cameras=first.cameras, num_frames=total, name=path.name)
    return _iterator_source(iter(source), num_frames)


def _iterator_source(frames_iter: Iterator[LightField], num_frames: int | None) -> VideoSource:
    """A forward-only source over one-frame light fields; keeps only the frames a later window still needs."""
    try:
        head = next(frames_iter)
    except StopIteration:
        raise ValueError("open_video: the frame iterator is empty") from None
    buffer: collections.OrderedDict[int, LightField] = collections.OrderedDict()
    state = {"next": 0, "pending": head}

    def pull() -> LightField | None:
        if state["pending"] is not None:
            frame, state["pending"] = state["pending"], None
        else:
            frame = next(frames_iter, None)
            if frame is None:
                return None
        if not isinstance(frame, LightField) or frame.num_frames != 1:
            raise TypeError(f"open_video: the iterator must yield one-frame LightFields, got {frame!r}")
        if frame.first_frame != state["next"]:
            raise ValueError(f"open_video: frame {state['next']} expected, the iterator gave frame {frame.first_frame}")
        if frame.cameras.to_dict() != head.cameras.to_dict():
            raise ValueError(f"open_video: frame {frame.first_frame} has another camera array than frame 0")
        state["next"] += 1
        return frame

    def read_parts(frames: range) -> list[LightField]:
        for old in [f for f in buffer if f < frames.start]:
            del buffer[old]  # windows move forward: earlier frames are never read again
        if buffer and frames.start < next(iter(buffer)):
            raise IndexError(f"frames {frames.start}.. were already released (an iterator source reads forward)")
        while state["next"] < frames.stop:
            frame = pull()
            if frame is None:
                break
            if frame.first_frame >= frames.start:
                buffer[frame.first_frame] = frame
        present = [buffer[f] for f in frames if f in buffer]
        if not present:
            raise EOFError(f"the frame iterator ended before frame {frames.start}")
        return present

    def read_iter(frames: range) -> LightField:
        present = read_parts(frames)
        return present[0] if len(present) == 1 else _concat(present)

    return VideoSource(read_iter, cameras=head.cameras, num_frames=num_frames, name=head.name, sequential=True,
                       read_parts=read_parts)


def _concat(frames: list[LightField]) -> LightField:
    first = frames[0]
    labels = None if first.labels is None else np.concatenate([f.labels for f in frames])
    depth = None if first.depth is None else np.concatenate([f.require_depth("open_video") for f in frames])
    return LightField(first.cameras, np.concatenate([f.color for f in frames]), depth,
                      labels=labels, color_encoding=first.color_encoding, frame_rate=first.frame_rate,
                      first_frame=first.first_frame, name=first.name)


def window_ranges(num_frames: int, *, window: int, step: int | None = None, frames: range | None = None) -> list[range]:
    """The windows of ``frames`` (default all ``num_frames``): ``window`` frames every ``step`` (default
    ``window``); the last window ends at the last frame (it may overlap its predecessor more)."""
    step = int(window) if step is None else int(step)
    if int(window) < 1 or step < 1:
        raise ValueError(f"window and step must be >= 1 frames, got window={window}, step={step}")
    if step > window:
        raise ValueError(f"step {step} > window {window} would skip frames")
    frames = range(num_frames) if frames is None else frames
    if len(frames) == 0 or frames.step != 1 or frames.start < 0 or frames.stop > num_frames:
        raise ValueError(f"frames {frames} must be a non-empty step-1 range within 0..{num_frames - 1}")
    w = min(int(window), len(frames))
    starts = list(range(frames.start, frames.stop - w + 1, step))
    if starts[-1] + w < frames.stop:
        starts.append(frames.stop - w)
    return [range(s, s + w) for s in starts]


def windows(source: VideoSource, *, window: int, step: int | None = None,
            frames: range | None = None) -> Iterator[LightField]:
    """The light fields of the windows of ``source`` (see :func:`window_ranges`); an iterator source of unknown
    length runs until its frames end."""
    for _, parts in window_parts(source, window=window, step=step, frames=frames):
        yield parts[0] if len(parts) == 1 else _concat(parts)


def window_parts(source: VideoSource, *, window: int, step: int | None = None,
                 frames: range | None = None) -> Iterator[tuple[range, list[LightField]]]:
    """(recording frames, the light fields that hold them) of each window of :func:`windows`, unjoined
    (:meth:`VideoSource.read_parts`)."""
    if source.num_frames is not None:
        for rng in window_ranges(source.num_frames, window=window, step=step, frames=frames):
            parts = source.read_parts(rng)
            got = sum(p.num_frames for p in parts)
            if got != len(rng):
                raise EOFError(f"{source.name or 'video'}: frames {rng.start}..{rng.stop - 1} asked for, the source "
                               f"gave {got} (it was said to hold {source.num_frames} frames)")
            yield rng, parts
        return
    # an iterator of unknown length: windows as window_ranges cuts them, until the frames end
    window = int(window)
    step = window if step is None else int(step)
    if window < 1 or step < 1:
        raise ValueError(f"window and step must be >= 1 frames, got window={window}, step={step}")
    if step > window:
        raise ValueError(f"step {step} > window {window} would skip frames")
    if frames is not None and (frames.step != 1 or frames.start < 0 or len(frames) == 0):
        raise ValueError(f"frames {frames} must be a non-empty step-1 range of frames >= 0")
    start = 0 if frames is None else frames.start
    stop = None if frames is None else frames.stop
    covered = start  # frames before this one are in a window already
    while stop is None or start < stop:
        end = start + window if stop is None else min(start + window, stop)
        try:
            parts = source.read_parts(range(start, end))
        except EOFError:
            return
        got = sum(p.num_frames for p in parts)
        if start + got <= covered:  # a short tail inside the window before: nothing new
            return
        yield range(start, start + got), parts
        covered = start + got
        if start + got < end or (stop is not None and start + got >= stop):
            return
        start += step
