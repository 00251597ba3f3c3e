"""The installed package: the compiled core loads and the CLI answers."""

import subprocess
import sys

import ptinav
from ptinav import cli, core


def test_compiled_core_reports_the_package_version():
    assert core._core_info()["version"] == ptinav.__version__
    assert core._core_info()["eigen"].startswith("3.")


def test_version_flag_prints_version_and_eigen(capsys):
    assert cli.main(["--version"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"ptinav {ptinav.__version__} (core {ptinav.__version__}, Eigen 3.")


def test_console_script_is_installed():
    res = subprocess.run(
        [sys.executable, "-m", "ptinav.cli", "--version"], capture_output=True, text=True, check=False
    )
    assert res.returncode == 0, res.stderr
    assert "ptinav" in res.stdout


def test_unknown_subcommand_is_a_usage_error_not_a_traceback(capsys):
    code = cli.main(["no-such-command"])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err
