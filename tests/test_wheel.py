"""roversim from a wheel in a fresh virtual environment (no system site packages, the pinned
versions of ``constraints.txt``), run from a folder outside the repository: the wheel holds the
shipped scenarios and the rover model as real files, ``roversim run`` finds its packaged default
and model and writes the same files and the same numbers as the development install, and
``roversim scenarios`` lists and copies. Slow (a wheel build and a fresh install from pip's
cache, about a minute or more), so ``heavy``."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.heavy

REPO = Path(__file__).resolve().parents[1]
PKG = REPO / "roversim"
PACKAGE_DATA = sorted([*(PKG / "scenarios").glob("*.yaml"), PKG / "assets" / "rover" / "rover.urdf"])
# what may differ between two identical runs: wall-clock timings (``timings_s``, a pair's
# ``seconds``) and the software versions (compared separately); drive.json also records the
# rover model's absolute path
VOLATILE_KEYS = {"timings_s", "seconds", "versions"}


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float = 900) -> str:
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{cmd}: exit {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-4000:]}"
    return r.stdout


def _clean_env() -> dict[str, str]:
    """The environment without anything pointing at this repository or the test's venv."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME", "PIP_REQUIRE_VIRTUALENV")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> dict[str, Path]:
    """A wheel built from a clean copy of the source tree, installed into a fresh venv."""
    base = tmp_path_factory.mktemp("wheel")
    # build from a copy: setuptools reuses a build/ folder in the source tree, whose stale
    # files would end up in the wheel
    src = base / "src"
    shutil.copytree(REPO, src, symlinks=True, ignore=shutil.ignore_patterns(
        ".git", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", "out", "runs"))
    env = _clean_env()
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(base / "dist"),
          str(src)], base, env)
    wheels = list((base / "dist").glob("roversim-*.whl"))
    assert len(wheels) == 1, wheels
    venv = base / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], base, env)
    _run([str(venv / "bin" / "pip"), "install", "-q", "-c", str(REPO / "constraints.txt"),
          str(wheels[0])], base, env)
    return {"wheel": wheels[0], "bin": venv / "bin", "base": base}


def test_wheel_holds_the_package_data_as_real_files(installed):
    with zipfile.ZipFile(installed["wheel"]) as z:
        names = set(z.namelist())
        for f in PACKAGE_DATA:
            arc = f.relative_to(REPO).as_posix()
            assert arc in names, arc
            info = z.getinfo(arc)
            assert (info.external_attr >> 16) & 0o170000 != 0o120000, f"{arc} is a symlink"
            assert z.read(arc) == f.read_bytes(), arc
        assert not any(n.startswith(("scenarios/", "assets/")) for n in names)


def _files(d: Path) -> set[str]:
    return {p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file()}


def _strip(x):
    """``x`` without the VOLATILE_KEYS at any depth."""
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if k not in VOLATILE_KEYS}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    return x


def test_installed_run_from_outside_the_repo_matches_the_dev_install(installed):
    base = installed["base"]
    wheel_cwd, dev_cwd = base / "wheel_run", base / "dev_run"
    wheel_cwd.mkdir(), dev_cwd.mkdir()
    args = ["run", "--distance", "5", "--out", "out"]
    _run([str(installed["bin"] / "roversim"), *args], wheel_cwd, _clean_env())
    _run([sys.executable, "-m", "roversim", *args], dev_cwd,
         {**_clean_env(), "PYTHONPATH": str(REPO)})
    a, b = wheel_cwd / "out", dev_cwd / "out"
    assert _files(a) == _files(b)
    assert {"summary.json", "report.md", "global_map.npz", "trajectory.csv"} <= _files(a)
    # the same dependency versions (constraints.txt) is what makes identical numbers a fair ask
    code = "import json; from roversim.versions import versions; print(json.dumps(versions()))"
    va = json.loads(_run([str(installed["bin"] / "python"), "-c", code], wheel_cwd, _clean_env()))
    vb = json.loads(_run([sys.executable, "-c", code], dev_cwd,
                         {**_clean_env(), "PYTHONPATH": str(REPO)}))
    assert va == vb, "the development environment does not have constraints.txt's versions"
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert sa["scenario"] == "default" and sa["pairs"], sa["scenario"]
    assert _strip(sa) == _strip(sb)
    data = sorted(f for f in _files(a) if f.endswith((".csv", ".npz", ".ply")))
    assert len(data) >= 5  # trajectory, poses, global map, scene, local maps
    for f in data:  # the data files hold no timings: byte-identical
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    da, db = (json.loads((d / "drive.json").read_text()) for d in (a, b))
    # the rover model each run loaded: the wheel's own copy, the source tree's for the dev run
    assert Path(da["rover"]["urdf"]).resolve().is_relative_to(installed["base"] / "venv")
    assert Path(db["rover"]["urdf"]).resolve() == (PKG / "assets" / "rover" / "rover.urdf")


def test_installed_scenarios_command_lists_and_copies(installed):
    cwd = installed["base"] / "scenarios_cmd"
    cwd.mkdir()
    roversim = str(installed["bin"] / "roversim")
    listed = _run([roversim, "scenarios"], cwd, _clean_env()).splitlines()
    assert [line.split()[0] for line in listed] == sorted(p.stem for p in (PKG / "scenarios").glob("*.yaml"))
    _run([roversim, "scenarios", "copy", "study_table1"], cwd, _clean_env())
    assert (cwd / "study_table1.yaml").read_bytes() == (PKG / "scenarios" / "study_table1.yaml").read_bytes()
    r = subprocess.run([roversim, "scenarios", "copy", "study_table1"], cwd=cwd, env=_clean_env(),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not overwritten" in r.stderr
    r = subprocess.run([roversim, "sweep", "scenarios/study_table1.yaml", "--out", "o"], cwd=cwd,
                       env=_clean_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "not a shipped scenario" in r.stderr


def test_installed_sweep_takes_a_shipped_name_and_open3d_imports(installed):
    cwd = installed["base"] / "sweep_cmd"
    cwd.mkdir()
    _run([str(installed["bin"] / "roversim"), "sweep", "study_table1", "--out", "o",
          "--trials", "2", "--workers", "1", "--no-progress"], cwd, _clean_env())
    rows = (cwd / "o" / "trials.csv").read_text().splitlines()
    assert len(rows) == 3  # header + 2 trials of the shipped Table 1 study
    assert json.loads((cwd / "o" / "summary.json").read_text())["trials_done"] == 2
    # the fresh venv has no system libusb either: the preload in `import roversim` is what works
    out = _run([str(installed["bin"] / "python"), "-c",
                "import roversim, open3d; print(open3d.__version__)"], cwd, _clean_env())
    assert out.strip().startswith("0.20")
