"""The device layer's layering (docs/devices.md, "Layout"): codecs do no I/O, emulators
import codecs and never a driver, and the simulator glue stays out of ``emulators/``."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "python" / "ptinav"

#: one codec per device
CODECS = ("lms200", "arcos", "vg700")
#: what a codec must not import: ports, sockets, threads, clocks, processes, files
IO_MODULES = (
    "serial",
    "threading",
    "_thread",
    "time",
    "socket",
    "select",
    "selectors",
    "termios",
    "tty",
    "pty",
    "os",
    "asyncio",
    "subprocess",
    "multiprocessing",
    "concurrent",
    "signal",
    "io",
    "pathlib",
)
#: the only parts of ptinav a codec may use
CODEC_MAY_IMPORT = ("ptinav.protocols", "ptinav.p3dx_geometry")


def imports_of(path: Path) -> set:
    """Every module a file imports, at any depth (function-level imports too); relative
    imports resolved against its package."""
    package = "ptinav." + ".".join(path.relative_to(PKG).with_suffix("").parts[:-1])
    package = package.rstrip(".")
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            found.add(mod)
            if mod in ("ptinav", "ptinav.devices", "ptinav.emulators", "ptinav.protocols"):
                found.update(f"{mod}.{a.name}" for a in node.names)  # from ptinav import devices
    return found


def under(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_every_device_has_a_codec_module():
    for name in CODECS:
        assert (PKG / "protocols" / f"{name}.py").is_file(), f"no codec protocols/{name}.py"


@pytest.mark.parametrize("name", CODECS + ("errors", "__init__"))
def test_a_codec_imports_no_port_thread_or_clock_and_no_driver(name):
    path = PKG / "protocols" / f"{name}.py"
    assert path.is_file(), f"no codec protocols/{name}.py"
    mods = imports_of(path)
    io = sorted(m for m in mods if under(m, IO_MODULES))
    assert not io, f"protocols/{name}.py imports {io}: a codec does no I/O"
    ours = sorted(
        m for m in mods if under(m, ("ptinav",)) and m != "ptinav" and not under(m, CODEC_MAY_IMPORT)
    )
    assert not ours, (
        f"protocols/{name}.py imports {ours}: a codec depends on no driver, emulator or simulator"
    )


def emulator_files():
    return sorted((PKG / "emulators").glob("*.py"))


def test_the_emulators_import_no_driver_and_no_simulator():
    files = emulator_files()
    assert {p.stem for p in files} >= {"lms200", "p3dx", "gyro"}
    for path in files:
        bad = sorted(
            m for m in imports_of(path) if under(m, ("ptinav.devices", "ptinav.nav", "ptinav.sim", "serial"))
        )
        assert not bad, f"emulators/{path.name} imports {bad}"


def test_each_device_emulator_imports_its_codec():
    want = {
        "lms200": "ptinav.protocols.lms200",
        "p3dx": "ptinav.protocols.arcos",
        "gyro": "ptinav.protocols.vg700",
    }
    for stem, codec in want.items():
        assert codec in imports_of(PKG / "emulators" / f"{stem}.py"), f"emulators/{stem}.py"


def test_the_simulator_glue_stands_beside_simulator_and_emulators():
    mods = imports_of(PKG / "emulated_robot.py")
    assert any(under(m, ("ptinav.sim",)) for m in mods)
    assert any(under(m, ("ptinav.emulators",)) for m in mods)
    for path in sorted((PKG / "sim").glob("*.py")):
        bad = sorted(m for m in imports_of(path) if under(m, ("ptinav.emulators", "ptinav.emulated_robot")))
        assert not bad, f"sim/{path.name} imports {bad}"


def test_a_driver_does_its_protocol_through_its_codec():
    """The drivers import their codecs (no second copy of a protocol in devices/)."""
    want = {
        "lms200": "ptinav.protocols.lms200",
        "p3dx": "ptinav.protocols.arcos",
        "gyro": "ptinav.protocols.vg700",
    }
    for stem, codec in want.items():
        mods = imports_of(PKG / "devices" / f"{stem}.py")
        assert any(under(m, (codec,)) for m in mods), f"devices/{stem}.py does not use {codec}"


def loaded_after(statement: str) -> list:
    """Modules of ptinav and pyserial loaded by ``statement`` in a fresh interpreter."""
    code = (
        f"import sys\n{statement}\n"
        "print('\\n'.join(sorted(m for m in sys.modules "
        "if m == 'serial' or m.startswith(('ptinav.', 'serial.')))))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True
    )
    return out.stdout.split()


def test_importing_the_emulators_loads_no_driver_and_no_pyserial():
    mods = loaded_after(
        "import ptinav.emulators, ptinav.emulators.lms200, "
        "ptinav.emulators.p3dx, ptinav.emulators.gyro, ptinav.emulators.pty"
    )
    assert "ptinav.protocols.lms200" in mods  # the import did happen
    bad = [m for m in mods if under(m, ("ptinav.devices", "ptinav.sim", "ptinav.nav", "serial"))]
    assert not bad, f"importing the emulators loaded {bad}"


def test_importing_the_codecs_loads_nothing_but_codecs():
    mods = loaded_after("import ptinav.protocols.lms200, ptinav.protocols.arcos, ptinav.protocols.vg700")
    assert "ptinav.protocols.arcos" in mods
    bad = [m for m in mods if not under(m, CODEC_MAY_IMPORT)]
    assert not bad, f"importing the codecs loaded {bad}"
