"""roversim as an installed tool: the shipped scenarios and the rover model are package data
found from any folder, the repository's old paths are symlinks to them, a missing packaged file
is an error (no silent fallback), ``roversim scenarios`` lists and copies, ``import roversim``
makes ``import open3d`` work, and the install commands of README and ``.ci/run`` agree with
``constraints.txt`` and ``pyproject.toml``."""

from __future__ import annotations

import ctypes.util
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from roversim import resources
from roversim.cli import main
from roversim.config import Scenario, load_scenario, scenario_source
from roversim.errors import ConfigError
from roversim.rover.rover import resolve_urdf

REPO = Path(__file__).resolve().parents[1]
PKG_SCENARIOS = REPO / "roversim" / "scenarios"
PKG_URDF = REPO / "roversim" / "assets" / "rover" / "rover.urdf"
SHIPPED = sorted(f[: -len(".yaml")] for f in os.listdir(PKG_SCENARIOS) if f.endswith(".yaml"))


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO)}


# --- package data and the repository's paths ---------------------------------------------------


def test_repo_root_folders_are_relative_symlinks_in_git():
    if shutil.which("git") is None or not (REPO / ".git").exists():
        pytest.skip("not a git checkout")
    out = subprocess.run(["git", "ls-files", "-s", "scenarios", "assets"], cwd=REPO,
                         capture_output=True, text=True, check=True).stdout.split("\n")
    modes = {line.split("\t")[1]: line.split()[0] for line in out if line}
    assert modes == {"scenarios": "120000", "assets": "120000"}  # 120000: a symlink
    for name, target in (("scenarios", "roversim/scenarios"), ("assets", "roversim/assets")):
        blob = subprocess.run(["git", "cat-file", "-p", f":{name}"], cwd=REPO,
                              capture_output=True, text=True, check=True).stdout
        assert blob == target  # relative, so a clone anywhere resolves it


def test_repo_root_paths_are_the_packaged_files():
    assert (REPO / "scenarios" / "study_table1.yaml").resolve() == \
        resources.scenario_path("study_table1").resolve() == \
        (PKG_SCENARIOS / "study_table1.yaml").resolve()
    assert (REPO / "assets" / "rover" / "rover.urdf").resolve() == \
        resources.rover_urdf().resolve() == PKG_URDF.resolve()


def test_shipped_scenarios_are_the_package_folder_and_all_load():
    assert list(resources.shipped_scenarios()) == SHIPPED
    assert "default" in SHIPPED and "study_table1" in SHIPPED
    for name in SHIPPED:
        by_name = load_scenario(name)
        by_file = Scenario.model_validate(yaml.safe_load(
            (PKG_SCENARIOS / f"{name}.yaml").read_text(encoding="utf-8")) or {})
        assert by_name.model_dump() == by_file.model_dump(), name
        assert Path(scenario_source(by_name)).resolve() == (PKG_SCENARIOS / f"{name}.yaml").resolve()


def test_no_scenario_is_the_packaged_default_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    scen = load_scenario(None)
    from_file = Scenario.model_validate(yaml.safe_load(
        (PKG_SCENARIOS / "default.yaml").read_text(encoding="utf-8")))
    assert scen.model_dump() == from_file.model_dump()
    assert scen.model_dump() != Scenario().model_dump()  # not the empty scenario's defaults


def test_missing_packaged_default_is_an_error_not_an_empty_scenario(tmp_path, monkeypatch):
    broken = tmp_path / "roversim"           # an installation without its data files
    (broken / "scenarios").mkdir(parents=True)
    monkeypatch.setattr(resources, "_root", lambda: broken)
    with pytest.raises(ConfigError, match="packaged file missing.*broken"):
        load_scenario(None)
    with pytest.raises(ConfigError, match="packaged file missing"):
        resolve_urdf(None)


def test_scenario_argument_is_a_path_first_then_a_shipped_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "default.yaml").write_text("name: mine\n")
    assert load_scenario("default.yaml").name == "mine"      # an existing file wins
    assert load_scenario("default").name == "default"        # no such file: the shipped one
    assert load_scenario("study_table1.yaml").name == "study_table1"
    with pytest.raises(ConfigError, match="nope.yaml: file not found and not a shipped scenario"):
        load_scenario("nope.yaml")
    with pytest.raises(ConfigError, match="file not found"):  # a folder part: a path, not a name
        load_scenario("elsewhere/study_table1.yaml")
    with pytest.raises(ConfigError, match="is a folder, not a YAML file"):
        load_scenario(".")


def test_missing_scenario_on_the_command_line_is_one_line_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "nope", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope: file not found and not a shipped scenario" in err
    assert "study_table1" in err  # the allowed names


# --- rover.urdf ----------------------------------------------------------------------------------


def test_rover_urdf_default_and_user_paths(tmp_path, monkeypatch):
    assert resolve_urdf(None).resolve() == PKG_URDF.resolve()
    sub, cwd = tmp_path / "scen", tmp_path / "cwd"
    sub.mkdir(), cwd.mkdir()
    monkeypatch.chdir(cwd)
    (sub / "s.yaml").write_text("rover:\n  urdf: beside.urdf\n")
    (sub / "beside.urdf").write_text("<robot/>")
    (cwd / "here.urdf").write_text("<robot/>")
    scen = load_scenario(sub / "s.yaml")
    assert resolve_urdf(scen.rover.urdf, scen) == sub / "beside.urdf"   # next to the scenario
    assert resolve_urdf("here.urdf", scen) == cwd / "here.urdf"         # else the working dir
    assert resolve_urdf(str(sub / "beside.urdf"), scen) == sub / "beside.urdf"  # absolute
    with pytest.raises(ConfigError, match=r"s\.yaml: rover\.urdf: rover URDF not found"):
        resolve_urdf("missing.urdf", scen)
    # the old default relative path is a user path now: outside the repository it is missing
    with pytest.raises(ConfigError, match="rover.urdf"):
        resolve_urdf("assets/rover/rover.urdf", scen)


def test_urdf_generator_writes_the_packaged_file(tmp_path, monkeypatch):
    from roversim.rover.urdf import default_urdf_path, urdf_text, write_urdf

    assert default_urdf_path().resolve() == PKG_URDF.resolve()
    monkeypatch.setattr(resources, "_root", lambda: tmp_path)  # write into a stand-in package
    assert write_urdf() == tmp_path / "assets" / "rover" / "rover.urdf"
    assert (tmp_path / "assets" / "rover" / "rover.urdf").read_text(encoding="utf-8") == urdf_text()


# --- roversim scenarios --------------------------------------------------------------------------


def test_scenarios_lists_every_shipped_scenario_with_its_first_comment(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == SHIPPED
    for line, name in zip(lines, SHIPPED):
        first = (PKG_SCENARIOS / f"{name}.yaml").read_text(encoding="utf-8").splitlines()[0]
        assert first.startswith("# ")  # every shipped scenario opens with its description
        assert line.split(None, 1)[1] == first[2:].strip()
    assert main(["scenarios", "list"]) == 0
    assert capsys.readouterr().out.splitlines() == lines


def test_scenarios_copy_writes_the_file_and_never_overwrites(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    original = (PKG_SCENARIOS / "study_table1.yaml").read_bytes()
    assert main(["scenarios", "copy", "study_table1"]) == 0
    assert (tmp_path / "study_table1.yaml").read_bytes() == original
    (tmp_path / "d").mkdir()
    assert main(["scenarios", "copy", "study_table1", "d"]) == 0        # into a folder
    assert (tmp_path / "d" / "study_table1.yaml").read_bytes() == original
    mine = tmp_path / "mine.yaml"
    mine.write_text("name: keep me\n")
    capsys.readouterr()
    assert main(["scenarios", "copy", "default", str(mine)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists, not overwritten" in err and "mine.yaml" in err
    assert mine.read_text() == "name: keep me\n"
    assert main(["scenarios", "copy", "default", ""]) == 2  # not ./default.yaml
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "DEST: empty path" in err and not (tmp_path / "default.yaml").exists()
    assert main(["scenarios", "copy", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a shipped scenario" in err
    assert not (tmp_path / "nope.yaml").exists()


def test_copied_scenario_runs_as_a_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["scenarios", "copy", "study_table1", "t1.yaml"]) == 0
    assert load_scenario("t1.yaml").model_dump() == load_scenario("study_table1").model_dump()


# --- Open3D after import roversim ----------------------------------------------------------------


def test_import_roversim_then_open3d_works_and_roversim_stays_light():
    r = subprocess.run([sys.executable, "-c", "import sys, roversim; "
                        "print(sorted(m for m in ('open3d', 'pybullet', 'scipy') if m in sys.modules))"],
                       env=_env(), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"  # the preload imports none of them
    r = subprocess.run([sys.executable, "-c", "import roversim, open3d; "
                        "print(open3d.geometry.PointCloud().is_empty())"],
                       env=_env(), capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "True"


def test_without_the_preload_open3d_fails_on_this_machine():
    """Shows the preload is what makes the previous test pass (machines without libusb)."""
    if ctypes.util.find_library("usb-1.0"):
        pytest.skip("a system libusb is installed: Open3D imports without the preload")
    r = subprocess.run([sys.executable, "-c", "import open3d"], env=_env(),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode != 0 and "libusb-1.0.so.0" in r.stderr


# --- install commands, constraints, CI -----------------------------------------------------------


def _readme_commands() -> list[str]:
    text = (REPO / "README.md").read_text(encoding="utf-8")
    section = text.split("## Two commands", 1)[1].split("\n## ", 1)[0]
    return re.findall(r"```bash\n(.*?)\n```", section, flags=re.S)


def test_readme_install_commands_use_the_constraints_and_ci_runs_the_test_command():
    main_cmd, test_cmd = _readme_commands()[:2]
    assert main_cmd == "pip install -c constraints.txt -e . && roversim run --out out/run"
    assert test_cmd == "pip install -c constraints.txt -e '.[test]' && python -m pytest"
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    i = next(k for k, line in enumerate(ci) if line.startswith(test_cmd))
    assert "README's test command" in ci[i - 1]
    assert any("python3 -m venv" in line for line in ci[:i])  # its own environment, first


def _requirement_names(reqs: list[str]) -> set[str]:
    return {re.split(r"[\s\[<>=!~;]", r, maxsplit=1)[0].lower().replace("_", "-") for r in reqs}


def test_constraints_pin_every_dependency_and_extra():
    tomllib = pytest.importorskip("tomllib")
    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    needed = _requirement_names(project["dependencies"])
    for extra in ("test", "ray", "rl"):
        needed |= _requirement_names(project["optional-dependencies"][extra])
    pins = {}
    for line in (REPO / "constraints.txt").read_text(encoding="utf-8").splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, version = line.partition("==")
            assert version and re.fullmatch(r"[0-9][0-9A-Za-z.+!-]*", version), line
            pins[name.lower().replace("_", "-")] = version
    assert needed <= set(pins), needed - set(pins)
    assert "roversim" not in pins


def test_test_extra_installs_what_the_tests_import():
    tomllib = pytest.importorskip("tomllib")
    test_extra = _requirement_names(tomllib.loads(
        (REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]["optional-dependencies"]["test"])
    # trimesh's sections need shapely and networkx, its ray queries rtree (found missing on a
    # fresh venv: test_shapes.py, test_world.py)
    assert {"pytest", "shapely", "networkx", "rtree"} <= test_extra



def _imported_distributions(folder: Path) -> set[str]:
    """The installed distributions of every absolute import in ``folder``'s Python files."""
    import ast
    import importlib.metadata

    modules: set[str] = set()
    for f in folder.rglob("*.py"):
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                modules |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules.add(node.module.split(".")[0])
    dists = importlib.metadata.packages_distributions()
    found = set()
    for m in modules:
        names = dists.get(m, [])
        if not names:  # a module of compiled files only (small_gicp): its own distribution
            try:
                names = [importlib.metadata.metadata(m)["Name"]]
            except importlib.metadata.PackageNotFoundError:
                names = []  # the standard library
        found |= {d.lower().replace("_", "-") for d in names}
    return found


def test_every_dependency_is_used_and_every_import_is_declared():
    """A runtime dependency the package never imports only makes installs heavier (trimesh and
    manifold3d were, though only the tests use trimesh); a third-party import of the package
    missing from the dependencies, or of the tests missing from the dependencies and extras,
    fails on a fresh machine."""
    tomllib = pytest.importorskip("tomllib")
    project = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    runtime = _requirement_names(project["dependencies"])
    extras = set().union(*(_requirement_names(v) for v in project["optional-dependencies"].values()))
    package = _imported_distributions(REPO / "roversim") - {"roversim"}
    assert runtime <= package, f"dependencies the package never imports: {runtime - package}"
    # the package may import an extra's library (ray, stable-baselines3) only where it is optional
    assert package <= runtime | extras, package - runtime - extras
    tests = _imported_distributions(REPO / "tests") - {"roversim"}
    assert tests <= runtime | extras, f"imported by the tests, not declared: {tests - runtime - extras}"


def test_every_shipped_scenario_is_described_in_the_docs():
    """docs/scenarios.md's table and README's list name every shipped scenario (README's
    list once missed three)."""
    table = (REPO / "docs" / "scenarios.md").read_text(encoding="utf-8")
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    for name in SHIPPED:
        assert f"`{name}`" in table, name
        assert f"`{name}`" in readme or f"`{name.replace('_terramechanics', '')}`" in readme, name
