"""What C and C++ libraries print straight to file descriptors 1 and 2, kept off the user's stdout.

Python's ``contextlib.redirect_stdout`` only swaps ``sys.stdout``; a native library (Warp's "CUDA driver not
found") writes to the process's descriptors, and a binding may write through ``sys.stdout`` as well. These context
managers point the descriptors elsewhere for the duration of a call. The descriptors are the process's, so
another thread printing at the same moment is caught too: keep the blocks short.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import os
import sys
import tempfile
from collections.abc import Iterator

__all__ = ["NativeOutput", "native_output_captured", "native_stderr_silenced"]


def _streams(fds: tuple[int, ...]):
    return [s for s in (sys.__stdout__, sys.__stderr__) if s is not None and _fileno(s) in fds]


def _flush_c_stdio() -> None:
    """``fflush(NULL)``: C's (and C++'s synchronised ``std::cout``'s) buffered output written out now, to the
    descriptor it is meant for, not to whatever the descriptor points at later."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _fileno(stream) -> int | None:
    try:
        return stream.fileno()
    except (OSError, ValueError, AttributeError):
        return None


@contextlib.contextmanager
def _redirected(fds: tuple[int, ...], target_fd: int) -> Iterator[None]:
    """``fds`` pointed at ``target_fd`` inside the block, restored after (a no-op where they cannot be dup'ed)."""
    saved: list[tuple[int, int]] = []
    try:
        for stream in _streams(fds):
            stream.flush()
        _flush_c_stdio()
        for fd in fds:
            saved.append((fd, os.dup(fd)))
    except OSError:
        for _, copy in saved:
            os.close(copy)
        yield
        return
    try:
        for fd, _ in saved:
            os.dup2(target_fd, fd)
        yield
    finally:
        for stream in _streams(fds):
            with contextlib.suppress(OSError, ValueError):
                stream.flush()
        _flush_c_stdio()
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)


@contextlib.contextmanager
def native_stderr_silenced() -> Iterator[None]:
    """File descriptor 2 pointed at the null device (what native code prints there is dropped), restored after."""
    with open(os.devnull, "w") as null, _redirected((2,), null.fileno()):
        yield


class NativeOutput:
    """The text native code printed inside :func:`native_output_captured` (``text``: after the block)."""

    def __init__(self):
        self.text = ""

    @property
    def lines(self) -> list[str]:
        return [line.strip() for line in self.text.splitlines() if line.strip()]


@contextlib.contextmanager
def native_output_captured() -> Iterator[NativeOutput]:
    """What a library prints inside the block — on file descriptors 1 and 2, and through ``sys.stdout`` /
    ``sys.stderr`` (a binding's ``PySys_WriteStdout``, as OpenEXR's "Exception raised reading pixel data") —
    kept from them; the text is in the yielded object's ``text`` after the block."""
    out = NativeOutput()
    python_side = io.StringIO()
    with tempfile.TemporaryFile(mode="w+b") as sink:
        try:
            with _redirected((1, 2), sink.fileno()), contextlib.redirect_stdout(python_side), \
                    contextlib.redirect_stderr(python_side):
                yield out
        finally:
            sink.seek(0)
            out.text = sink.read().decode("utf-8", "replace") + python_side.getvalue()
