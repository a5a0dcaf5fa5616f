"""The package installs non-editable and imports from the installed copy.

An editable install (``pip install -e .``) imports from the checkout, so a
subpackage missing from ``[tool.setuptools] packages`` in pyproject.toml, or a
data file missing from ``package-data``, goes unnoticed there. This test builds
the package from a copy of exactly what a source distribution holds
(pyproject.toml, README.md, steerfeel/, identification/), installs it with
``pip install --target`` (no network: ``--no-deps --no-build-isolation``, so
the build backend of the ``test`` extra is used) and imports steerfeel,
identification and every subpackage of the checkout from that directory, in a
fresh interpreter whose working directory is not the checkout.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TOP_LEVEL = ("steerfeel", "identification")


def _subpackages():
    """Every package of the checkout: a directory under a top-level package holding ``__init__.py``."""
    names = []
    for top in TOP_LEVEL:
        for init in sorted((ROOT / top).rglob("__init__.py")):
            rel = init.parent.relative_to(ROOT)
            if "__pycache__" not in rel.parts:
                names.append(".".join(rel.parts))
    return names


def _data_files():
    """Files of the checkout's ``data/`` directories, relative to the root (package data)."""
    return sorted(
        str(p.relative_to(ROOT))
        for top in TOP_LEVEL
        for p in (ROOT / top).rglob("data/*")
        if p.is_file() and "__pycache__" not in p.parts
    )


def test_subpackages_found():
    names = _subpackages()
    assert set(TOP_LEVEL) <= set(names)
    assert "identification.fit" in names and "steerfeel.plots" in names


@pytest.mark.slow  # about 20 s: a wheel build and a fresh interpreter importing every subpackage
def test_non_editable_install_imports(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    for top in TOP_LEVEL:
        shutil.copytree(ROOT / top, src / top, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    site = tmp_path / "site"
    pip = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "--disable-pip-version-check",
            "-q",
            "--target",
            str(site),
            str(src),
        ],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert pip.returncode == 0, pip.stdout + pip.stderr

    script = """
import importlib, json, sys
from importlib.metadata import entry_points
out = {}
for name in json.loads(sys.argv[1]):
    module = importlib.import_module(name)
    out[name] = module.__file__
script = [ep for ep in entry_points(group="console_scripts") if ep.name == "steerfeel"]
out["console_script"] = callable(script[0].load()) if script else None
print(json.dumps(out))
"""
    names = _subpackages()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env.update(PYTHONPATH=str(site), MPLBACKEND="Agg", OPENBLAS_NUM_THREADS="1")
    run = subprocess.run(
        [sys.executable, "-c", script, json.dumps(names)], capture_output=True, text=True, cwd=tmp_path, env=env
    )
    assert run.returncode == 0, f"import from the installed copy failed:\n{run.stderr}"
    found = json.loads(run.stdout.strip().splitlines()[-1])
    outside = {n: f for n, f in found.items() if n != "console_script" and not Path(f).is_relative_to(site)}
    assert not outside, f"imported from outside the installed copy: {outside}"
    assert found["console_script"] is True, "the steerfeel console script does not load"

    missing = [f for f in _data_files() if not (site / f).is_file()]
    assert not missing, f"package data not installed: {missing}"
