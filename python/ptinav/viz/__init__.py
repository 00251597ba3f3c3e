"""See what the robot sees: figures, animation, Open3D terrain clouds and the live view
(docs/visualisation.md).

Only NumPy, matplotlib and Pillow are needed to import this package and to draw the
figures. Open3D (terrain clouds) and foxglove-sdk (live view, MCAP recording) are the
optional extra ``viz``; without them those parts raise :class:`MissingExtra`, whose
message is one line naming the pip command. When such a package is installed but cannot
load a shared library of the system (Open3D's wheel needs libusb, and EGL to render
without a display), they raise :class:`MissingSystemLibrary`, whose one line names the
library and the Debian packages to install instead.
"""

from __future__ import annotations

import importlib
import re
from pathlib import Path
from typing import Callable, Optional

EXTRA_INSTALL = "pip install 'ptinav[viz]'"

#: Debian packages Open3D needs beyond its wheel: libusb-1.0-0 (loaded by the open3d-cpu
#: wheel on import) and EGL with Mesa's drivers (offscreen rendering without a display;
#: docs/visualisation.md, "The terrain cloud").
OPEN3D_DEBIAN_PACKAGES = ("libusb-1.0-0", "libegl1", "libegl-mesa0", "libgl1-mesa-dri")

#: The dynamic loader's words for a shared library it cannot find or open (glibc's
#: "cannot open shared object file", as ImportError from an extension module or OSError
#: from ctypes), and the library's file name in them.
_LOADER_FAILURE = re.compile(r"cannot open shared object file|cannot load library|Library not loaded")
_SHARED_LIBRARY = re.compile(r"(lib[A-Za-z0-9_.+-]*?\.so(?:\.[0-9]+)*)\b")


class MissingExtra(ImportError):
    """An optional package of the ``viz`` extra is not installed (one-line message)."""


class MissingSystemLibrary(MissingExtra):
    """An optional package is installed but cannot load a shared library of the system
    (one-line message naming the library and the Debian packages)."""


def missing_shared_library(exc: BaseException) -> Optional[str]:
    """The file name of the shared library whose absence made ``exc``, or None when ``exc``
    is not the loader's failure to find one (e.g. the module itself is not installed)."""
    text = str(exc)
    if not _LOADER_FAILURE.search(text):
        return None
    m = _SHARED_LIBRARY.search(text)
    return m.group(1) if m else "a shared library"


def require(module: str, purpose: str, debian_packages: tuple = ()):
    """Import ``module``, or raise :class:`MissingExtra` naming ``purpose`` and the pip command
    when it is not installed, or :class:`MissingSystemLibrary` naming the missing shared
    library and ``apt install`` of ``debian_packages`` when it is installed but cannot load."""
    top = module.split(".")[0]
    try:
        return importlib.import_module(module)
    except (ImportError, OSError) as exc:
        library = missing_shared_library(exc)
        if library is not None:
            fix = (
                f"install the system libraries it needs with: apt install {' '.join(debian_packages)}"
                if debian_packages
                else f"install the Debian package that provides {library}"
            )
            raise MissingSystemLibrary(
                f"{purpose}: the Python package '{top}' is installed but cannot load the system "
                f"library {library}; {fix}"
            ) from None
        if isinstance(exc, OSError):
            raise MissingExtra(
                f"{purpose}: importing the Python package '{top}' failed ({type(exc).__name__}: {exc})"
            ) from None
        raise MissingExtra(
            f"{purpose} needs the Python package '{top}' "
            f"({type(exc).__name__}: {exc}); install it with: {EXTRA_INSTALL}"
        ) from None


from ptinav.viz.points import ScanPointRecorder, ScanPoints, register_cycle_points  # noqa: E402
from ptinav.viz.rundata import RunData, load_run, save_view_data  # noqa: E402


def write_run_figures(
    result, out_dir, animation: bool = True, cloud: bool = True, log: Optional[Callable[[str], None]] = None
) -> list:
    """Draw the figures of a simulated run into ``out_dir`` (docs/visualisation.md).

    Writes ``terrain.png``, ``maps.png``, ``histogram_avoidance.png`` and
    ``histogram_valley.png`` (when those moments occur), ``animation.gif`` (and
    ``animation.mp4`` where ffmpeg exists) unless ``animation`` is false, and ``cloud.png``
    (Open3D) when ``cloud`` is true and ``points.npz`` lies in ``out_dir``.

    Parameters
    ----------
    result : ptinav.sim.run.SimResult
        The run (with its records, terrain and navigation cycle).
    out_dir : path
        The run directory (``save_run`` has written into it).
    animation, cloud : bool
        Draw the animation / the Open3D cloud.
    log : callable, optional
        Receives one line per skipped figure and the reason (default: print).

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    from ptinav.viz import plots

    say = log if log is not None else print
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = plots.write_static_figures(result, out, log=say)
    if animation:
        from ptinav.viz.animation import write_animation

        written += write_animation(result, out, log=say)
    if cloud:
        if (out / "points.npz").exists():
            try:
                from ptinav.viz.cloud import render_png

                png = render_png(load_run(out), out / "cloud.png")
                written.append(png)
            except MissingExtra as exc:
                say(f"cloud.png skipped: {exc}")
            except (ValueError, RuntimeError) as exc:  # nothing to draw, or no rendering context
                say(f"cloud.png skipped: {exc}")
        else:
            say("cloud.png skipped: no points.npz in the run directory")
    return written


__all__ = [
    "EXTRA_INSTALL",
    "OPEN3D_DEBIAN_PACKAGES",
    "MissingExtra",
    "MissingSystemLibrary",
    "missing_shared_library",
    "require",
    "RunData",
    "load_run",
    "save_view_data",
    "ScanPointRecorder",
    "ScanPoints",
    "register_cycle_points",
    "write_run_figures",
]
