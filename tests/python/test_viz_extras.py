"""The optional visualisation packages: a package that is not installed names the pip
command; a package that is installed but cannot load a shared library of the system names
that library and the Debian packages (docs/visualisation.md, "The terrain cloud")."""

from __future__ import annotations

import importlib

import pytest

from ptinav import viz
from ptinav.viz import MissingExtra, MissingSystemLibrary, require

APT = "apt install libusb-1.0-0 libegl1 libegl-mesa0 libgl1-mesa-dri"


def failing_import(monkeypatch, module: str, exc: BaseException):
    """Make importlib.import_module raise ``exc`` for ``module`` and its submodules."""
    real = importlib.import_module

    def fake(name, *a, **k):
        if name == module or name.startswith(module + "."):
            raise exc
        return real(name, *a, **k)

    monkeypatch.setattr(importlib, "import_module", fake)


def test_a_package_that_is_not_installed_names_the_pip_command(monkeypatch):
    failing_import(monkeypatch, "open3d", ModuleNotFoundError("No module named 'open3d'", name="open3d"))
    with pytest.raises(MissingExtra) as exc:
        require("open3d", "the terrain cloud (Open3D)", viz.OPEN3D_DEBIAN_PACKAGES)
    msg = str(exc.value)
    assert not isinstance(exc.value, MissingSystemLibrary)
    assert "pip install 'ptinav[viz]'" in msg and "apt" not in msg and "\n" not in msg


@pytest.mark.parametrize(
    "exc, library",
    [
        # an extension module whose dependency the loader cannot find (open3d-cpu on Debian)
        (
            ImportError("libusb-1.0.so.0: cannot open shared object file: No such file or directory"),
            "libusb-1.0.so.0",
        ),
        # ctypes.CDLL of a library that is absent, with its full path
        (
            OSError(
                "/usr/lib/x86_64-linux-gnu/libEGL.so.1: cannot open shared object file: "
                "No such file or directory"
            ),
            "libEGL.so.1",
        ),
    ],
)
def test_an_installed_package_missing_a_system_library_names_it_and_the_debian_packages(
    monkeypatch, exc, library
):
    failing_import(monkeypatch, "open3d", exc)
    with pytest.raises(MissingSystemLibrary) as err:
        require("open3d", "the terrain cloud (Open3D)", viz.OPEN3D_DEBIAN_PACKAGES)
    msg = str(err.value)
    assert library in msg and APT in msg and "is installed" in msg
    assert "pip install" not in msg and "\n" not in msg


def test_the_cloud_reports_the_missing_library_through_open3d_available(monkeypatch):
    from ptinav.viz import cloud

    failing_import(
        monkeypatch,
        "open3d",
        ImportError("libusb-1.0.so.0: cannot open shared object file: No such file or directory"),
    )
    reason = cloud.open3d_available()
    assert reason is not None and "libusb-1.0.so.0" in reason and APT in reason
    failing_import(monkeypatch, "open3d", ModuleNotFoundError("No module named 'open3d'", name="open3d"))
    reason = cloud.open3d_available()
    assert reason is not None and "pip install 'ptinav[viz]'" in reason


def test_an_import_error_that_is_no_loader_failure_is_not_blamed_on_the_system():
    assert viz.missing_shared_library(ImportError("No module named 'open3d'")) is None
    assert viz.missing_shared_library(ImportError("cannot import name 'pybind' from 'open3d'")) is None
    assert (
        viz.missing_shared_library(
            ImportError("libgomp.so.1: cannot open shared object file: No such file or directory")
        )
        == "libgomp.so.1"
    )


def test_without_debian_packages_the_message_still_names_the_library(monkeypatch):
    failing_import(
        monkeypatch,
        "foxglove",
        ImportError("libssl.so.3: cannot open shared object file: No such file or directory"),
    )
    with pytest.raises(MissingSystemLibrary) as err:
        require("foxglove", "the live view (Foxglove)")
    assert "libssl.so.3" in str(err.value) and "Debian package that provides libssl.so.3" in str(err.value)
