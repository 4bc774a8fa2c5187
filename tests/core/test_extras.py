"""The core installs and imports without the plugin families' libraries (issue 7.12).

A fresh virtual environment sees this environment's packages except the plugin libraries
(pymunk, osqp, qpsolvers, dartpy, torch), which an import hook hides; there,
``import hristudy.core`` works and validating the shipped study names the extra to install.
The slow test does the same with a real ``pip install .`` (no extras) in a fresh venv.
"""

import subprocess
import sys
import sysconfig
import tomllib
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PLUGIN_LIBRARIES = ("pymunk", "osqp", "qpsolvers", "dartpy", "torch")

HIDE = f"""
import importlib.abc, sys
class _Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {PLUGIN_LIBRARIES!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None
sys.meta_path.insert(0, _Hide())
"""


def _bare_env(tmp_path: Path) -> Path:
    env = tmp_path / "env"
    venv.create(env, with_pip=False)
    site = next((env / "lib").glob("python3*/site-packages"))
    (site / "_hide_plugin_libraries.py").write_text(HIDE)
    ours = sysconfig.get_paths()["purelib"]
    (site / "00-hide.pth").write_text(
        f"import _hide_plugin_libraries; import site; site.addsitedir({ours!r})\n"
    )
    return env / "bin" / "python"


def _check(python: Path) -> None:
    code = (
        "import sys, hristudy.core, hristudy.core.cli, hristudy.core.registry as r; "
        "r.load_plugins(); "
        f"loaded = [m for m in {PLUGIN_LIBRARIES!r} if m in sys.modules]; "
        "assert not loaded, loaded"
    )
    subprocess.run([str(python), "-c", code], check=True, timeout=120, cwd=ROOT)
    out = subprocess.run(
        [str(python), "-m", "hristudy.core.cli", "validate", "studies/accompany.toml"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )
    err = " ".join(out.stderr.split())
    assert out.returncode == 2, out.stderr
    assert "world: simulator 'field' needs pymunk, which is not installed" in err
    assert "pip install 'hristudy[field]'" in err
    assert "Traceback" not in err


def test_core_without_plugin_libraries(tmp_path):
    _check(_bare_env(tmp_path))


def test_plugin_libraries_are_extras_not_requirements():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    required = " ".join(project["dependencies"])
    for library in PLUGIN_LIBRARIES:
        assert library not in required
    extras = project["optional-dependencies"]
    field = {d.split(">")[0] for d in extras["field"]}
    assert field == {"pymunk", "daqp", "osqp", "qpsolvers", "clarabel"}
    assert extras["arm"][0].startswith("dartpy") and extras["torch"][0].startswith("torch")


def test_core_never_imports_the_shipped_plugins_at_module_level():
    for path in (ROOT / "core").rglob("*.py"):
        for line in path.read_text().splitlines():
            assert not line.startswith(("import hristudy.plugins", "from hristudy.plugins")), path


@pytest.mark.slow
def test_pip_install_without_extras(tmp_path):
    env = tmp_path / "env"
    venv.create(env, with_pip=True)
    python = env / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "-q", str(ROOT)], check=True, timeout=1200)
    _check(python)


def _run_env():
    """The environment of a user's command: no test fixture on the path."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return env


def test_test_fixtures_stay_out_of_the_run_environment():
    import json

    out = subprocess.run(
        [sys.executable, "-m", "hristudy.core.cli", "plugins", "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
        env=_run_env(),
        check=True,
    )
    data = json.loads(out.stdout)
    assert "toy" not in data["plugins"] and "hristudy-toy" not in data["distributions"]


def test_the_kit_runs_from_the_run_environment():
    out = subprocess.run(
        [sys.executable, "-m", "hristudy.core.cli", "check", "kf-cv"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
        env=_run_env(),
    )
    assert out.returncode == 0, out.stdout + out.stderr
    lines = out.stdout.splitlines()
    assert len(lines) >= 8 and all(line.startswith("ok   ") for line in lines), out.stdout
