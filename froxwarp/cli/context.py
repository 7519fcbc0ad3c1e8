"""What every subcommand shares: the per-invocation :class:`Context` and the errors that become exit codes."""

from __future__ import annotations

import argparse
import contextlib
import re
from collections.abc import Iterable

from .._device import StageTimer, available_memory, resolve_device

__all__ = ["EXIT_DEVICE", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE", "CLIError", "Context",
           "DeviceUnavailable", "RenderingUnavailable", "ResourceError", "available_memory", "check_memory",
           "resolve_cli_device", "scene_rendering"]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_USAGE = 2
EXIT_DEVICE = 3
EXIT_INTERRUPTED = 130


class CLIError(Exception):
    """Bad input or usage, reported as one line; exit code :data:`EXIT_USAGE` unless ``code`` says otherwise."""

    code = EXIT_USAGE


class DeviceUnavailable(CLIError):
    """The requested Warp device does not exist on this machine (exit :data:`EXIT_DEVICE`)."""

    code = EXIT_DEVICE


class RenderingUnavailable(DeviceUnavailable):
    """pyrender could not render offscreen (no EGL / OpenGL): exit :data:`EXIT_DEVICE`."""


class ResourceError(CLIError):
    """The job needs more memory than the machine (or device) has: one line saying what to make smaller
    (exit :data:`EXIT_USAGE`: the size is a value the user chose)."""


_GL_WORDS = ("EGL", "OpenGL", "GLX", "libGL", "OSMesa", "pyglet")


@contextlib.contextmanager
def scene_rendering():
    """Turn a failure of pyrender's offscreen OpenGL (EGL, or the platform ``PYOPENGL_PLATFORM`` names) into
    :class:`RenderingUnavailable` with a hint."""
    try:
        yield
    except (MemoryError, CLIError, KeyboardInterrupt):
        raise
    except Exception as exc:  # noqa: BLE001 - PyOpenGL raises its own types (NullFunctionError, GLError, ...)
        module = type(exc).__module__ or ""
        if module.startswith("froxwarp"):  # froxwarp's own errors (e.g. views above the OpenGL size limit)
            raise
        text = f"{type(exc).__name__}: {exc}"
        if module.startswith(("OpenGL", "pyglet", "pyrender")) or any(word in text for word in _GL_WORDS):
            import os

            platform = os.environ.get("PYOPENGL_PLATFORM", "")
            via = f"PYOPENGL_PLATFORM={platform}" if platform else "EGL"
            hint = ("unset PYOPENGL_PLATFORM or set it to egl, and " if platform and platform != "egl" else "")
            raise RenderingUnavailable(
                f"rendering the scene needs offscreen OpenGL; {via} failed ({text.splitlines()[0][:200]}); "
                f"{hint}on Debian/Ubuntu install libegl1 libegl-mesa0 libgl1-mesa-dri (or the NVIDIA EGL driver), "
                "or give froxwarp a light field made elsewhere") from None
        raise


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.0f} MiB"


def check_memory(need: float, what: str, change: str, device=None) -> None:
    """:class:`ResourceError` when ``need`` bytes (``what``: e.g. "the light field (16 views of 100000x100000
    px)") exceed what :func:`available_memory` reports; ``change`` says which options to make smaller."""
    have = available_memory(device)
    if have is not None and need > have:
        where = f"{device}" if device is not None and getattr(device, "is_cuda", False) else "this machine"
        raise ResourceError(f"{what} needs about {_gib(need)}, {where} has {_gib(have)} available; {change}")


def resolve_cli_device(name: str | None):
    """``auto`` / ``cpu`` / ``cuda`` / ``cuda:N`` → a Warp device (:func:`froxwarp._device.resolve_device`);
    :class:`DeviceUnavailable` for a CUDA device this machine lacks, :class:`CLIError` for other names."""
    import warp as wp

    name = (name or "auto").strip().lower()
    if name != "cpu" and not re.fullmatch(r"auto|cuda(:\d+)?", name):
        raise CLIError(f"--device {name!r}: expected auto, cpu, cuda or cuda:N")
    try:
        return resolve_device(None if name == "auto" else name)
    except ValueError:
        count = wp.get_cuda_device_count()
        have = f"{count} CUDA device(s)" if count else "no CUDA device (no GPU or no driver)"
        raise DeviceUnavailable(f"--device {name}: this machine has {have}; use --device cpu") from None


class Context:
    """Per-invocation state: the resolved device, where messages go, progress bars and stage timings."""

    def __init__(self, args: argparse.Namespace, stdout, stderr):
        self.args = args
        self.stdout = stdout
        self.stderr = stderr
        self.json = bool(getattr(args, "json", False))
        self.quiet = bool(getattr(args, "quiet", False))
        #: stage seconds, log lines and progress bars (on stderr unless ``--quiet`` or ``--json``)
        self.stages = StageTimer(None, True, log=stderr if self.show_progress else None)
        self.timings = self.stages.seconds
        self.stage = self.stages.stage
        self.log = self.stages.log
        #: set by a command whose library threads may outlive it (the viewer): the command line then ends the
        #: process once its output is written instead of waiting for them at exit
        self.end_process = False

    @property
    def show_progress(self) -> bool:
        """Log lines go to stderr unless ``--quiet`` or ``--json``."""
        return not (self.quiet or self.json)

    @property
    def show_bars(self) -> bool:
        """Progress bars too, but only on a terminal (never into a redirected log)."""
        return self.stages.bars

    def progress(self, iterable: Iterable | None = None, *, desc: str, total: int | None = None, unit: str = "it"):
        """A progress bar on stderr (off with ``--quiet`` / ``--json``, and when stderr is no terminal)."""
        return self.stages.progress(iterable, desc=desc, total=total, unit=unit)

    @property
    def device(self):
        """The Warp device named by ``--device`` (``auto``: CUDA when present, else the CPU)."""
        if self.stages.device is None:
            self.stages.device = resolve_cli_device(getattr(self.args, "device", "auto"))
        return self.stages.device
