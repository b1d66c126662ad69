"""The package as a user gets it: every import declared, and a built wheel that works on its
own (every module imports from the installed copy, the data files are found, the CLI runs).

The wheel is built from a copy of the sources without build isolation (nothing is downloaded
in a test) and installed with ``pip --target`` into a temporary folder that is put first on
``PYTHONPATH``; the subprocesses run outside the source tree and check that each module's
file lies inside that folder, so the checkout (or its editable install) cannot stand in for
it.  ``.ci/run`` does the same with a fresh virtual environment and the README's main command.
"""
from __future__ import annotations

import ast
import importlib.metadata as md
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "glyphvec"


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _package_modules() -> list[str]:
    """Every module of the source package, dotted (``glyphvec.x``, ``glyphvec.sub.y``)."""
    out = []
    for f in sorted(PKG.rglob("*.py")):
        parts = f.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__main__":  # runs the command line when imported
            continue
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.append(".".join(parts))
    return out


def _third_party_imports() -> dict[str, set[str]]:
    """Top-level names the package imports that are neither stdlib nor glyphvec itself."""
    found: dict[str, set[str]] = {}
    for f in PKG.rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text("utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            for n in names:
                top = n.split(".")[0]
                if top not in sys.stdlib_module_names and top != "glyphvec":
                    found.setdefault(top, set()).add(str(f.relative_to(ROOT)))
    return found


def test_every_import_of_the_package_is_a_declared_core_dependency():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["project"]
    declared = {_norm(re.match(r"[A-Za-z0-9._-]+", r).group(0))
                for r in project["dependencies"]}
    dists = md.packages_distributions()
    missing = []
    for name, files in sorted(_third_party_imports().items()):
        owners = {_norm(d) for d in dists.get(name, [])}
        if not owners:
            missing.append(f"{name} (not installed here; imported by {sorted(files)[0]})")
        elif not owners & declared:
            missing.append(f"{name} (from {sorted(owners)}; imported by {sorted(files)[0]})")
    assert not missing, "imports not declared in pyproject.toml dependencies: " + \
        "; ".join(missing)
    assert "tqdm" in _third_party_imports()  # the check does see the package's imports


@pytest.fixture(scope="module")
def wheel_site(tmp_path_factory):
    """(wheel file, the folder it was installed into with ``pip --target``)."""
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(PKG, src / "glyphvec",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    pip = [sys.executable, "-m", "pip", "-q", "--disable-pip-version-check"]
    r = subprocess.run(pip + ["wheel", "--no-deps", "--no-build-isolation", "-w",
                              str(base / "dist"), str(src)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    (wheel,) = (base / "dist").glob("glyphvec-*.whl")
    site = base / "site"
    r = subprocess.run(pip + ["install", "--no-deps", "--no-index", "--target", str(site),
                              str(wheel)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    return wheel, site


def _run_installed(site: Path, args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(site))
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=300)


def test_wheel_holds_the_package_and_its_data_only(wheel_site):
    wheel, _ = wheel_site
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops <= {"glyphvec", wheel.name.split("-py3")[0] + ".dist-info"}, tops
    for m in _package_modules():
        path = m.replace(".", "/")
        assert f"{path}.py" in names or f"{path}/__init__.py" in names, m
    assert sum(n.startswith("glyphvec/data/templates/") and n.endswith(".json")
               for n in names) == len(list((PKG / "data" / "templates").glob("*.json")))
    assert "glyphvec/weights/default.safetensors" in names
    # nothing of the checkout's working material (runs, tests, docs, benches)
    assert not any(n.startswith(("runs/", "tests/", "docs/", "bench/")) for n in names)


def test_every_module_imports_from_the_installed_wheel(wheel_site, tmp_path):
    _, site = wheel_site
    script = f"""
import importlib, json, sys
mods = {_package_modules()!r}
files = {{m: importlib.import_module(m).__file__ for m in mods}}
from glyphvec.model.templates import letter_templates, template_dir
from glyphvec.apps.predict import DEFAULT_MODEL
from glyphvec.model.network import load_weights
model = load_weights(DEFAULT_MODEL)
print(json.dumps({{"files": files, "templates": str(template_dir()),
                  "letters": sorted(letter_templates()), "model": str(DEFAULT_MODEL),
                  "alphabet": model.cfg.alphabet}}))
"""
    r = _run_installed(site, [sys.executable, "-c", script], tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    got = json.loads(r.stdout.strip().splitlines()[-1])
    outside = {m: f for m, f in got["files"].items()
               if not Path(f).resolve().is_relative_to(site.resolve())}
    assert not outside, f"imported from outside the installed wheel: {outside}"
    assert Path(got["templates"]).resolve().is_relative_to(site.resolve())
    assert Path(got["model"]).resolve().is_relative_to(site.resolve())
    assert got["letters"] == list("ABCDEFGHIJKLMNOPQRSTUVWXYZ")
    assert got["alphabet"] == "ABCDEFGHIJKLMNOPQRSTUVWXYZ"


@pytest.mark.parametrize("args", [["--help"], ["vectorize", "--help"]])
def test_installed_command_line_runs(wheel_site, tmp_path, args):
    _, site = wheel_site
    exe = site / "bin" / "glyphvec"
    assert exe.is_file(), "the wheel installs no glyphvec command"
    r = _run_installed(site, [str(exe)] + args, tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Usage: glyphvec" in r.stdout
    if args[0] == "vectorize":
        assert "--max-error" in r.stdout and "--format" in r.stdout
    else:
        assert "vectorize" in r.stdout and "train" in r.stdout
    assert "Traceback" not in r.stderr
