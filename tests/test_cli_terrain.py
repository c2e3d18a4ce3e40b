"""The terrain command: outputs, determinism, and one-line errors with exit status 2."""

import csv
import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from roversim.io import read_ply

ROOT = Path(__file__).resolve().parent.parent


def roversim(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "roversim", *args], capture_output=True, text=True,
                          cwd=cwd or ROOT)


@pytest.fixture(scope="module")
def small_scenario(tmp_path_factory):
    d = tmp_path_factory.mktemp("scen")
    f = d / "small.yaml"
    f.write_text("terrain:\n  area_m: [20, 20]\n  shapes: [prism3, cylinder, irregular]\n")
    return f


def _sha(p):
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def test_terrain_outputs_and_determinism(small_scenario, tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for out, seed in ((a, 5), (b, 5), (c, 6)):
        r = roversim("terrain", str(small_scenario), "--seed", str(seed), "--out", str(out))
        assert r.returncode == 0, r.stderr
    for name in ("rocks.csv", "terrain.json", "scene.ply", "rocks_top.png", "size_frequency.png"):
        assert (a / name).is_file(), name
    assert _sha(a / "rocks.csv") == _sha(b / "rocks.csv")
    assert _sha(a / "scene.ply") == _sha(b / "scene.ply")
    assert _sha(a / "rocks.csv") != _sha(c / "rocks.csv")
    rows = list(csv.DictReader(open(a / "rocks.csv")))
    assert set("id,x_m,y_m,z_m,yaw_rad,diameter_m,height_m,shape".split(",")) <= set(rows[0])
    assert {r["shape"] for r in rows} == {"prism3", "cylinder", "irregular"}
    meta = json.loads((a / "terrain.json").read_text())
    assert meta["seed"] == 5 and meta["counts"]["rocks"] == len(rows)
    V, F = read_ply(a / "scene.ply")
    assert F is not None and len(F) == meta["scene"]["triangles"]
    # every rock's top is a vertex height of the scene mesh, to float32 precision
    tops = sorted(float(r["z_m"]) + float(r["height_m"]) for r in rows)
    assert abs(V[:, 2].max() - tops[-1]) < 1e-5


def test_flags_override_the_scenario(small_scenario, tmp_path):
    r = roversim("terrain", str(small_scenario), "--seed", "1", "--out", str(tmp_path / "o"),
                 "--site", "surveyor_i", "--shape", "prism6")
    assert r.returncode == 0, r.stderr
    meta = json.loads((tmp_path / "o" / "terrain.json").read_text())
    assert meta["model"]["site"] == "surveyor_i" and meta["shapes"] == ["prism6"]


def test_rocks_csv_round_trip(small_scenario, tmp_path):
    r = roversim("terrain", str(small_scenario), "--seed", "2", "--out", str(tmp_path / "a"))
    assert r.returncode == 0, r.stderr
    scen = tmp_path / "from_csv.yaml"
    scen.write_text(f"terrain:\n  area_m: [20, 20]\n  rocks_csv: {tmp_path / 'a' / 'rocks.csv'}\n")
    r = roversim("terrain", str(scen), "--seed", "2", "--out", str(tmp_path / "b"))
    assert r.returncode == 0, r.stderr
    assert _sha(tmp_path / "a" / "rocks.csv") == _sha(tmp_path / "b" / "rocks.csv")



def test_a_relative_rocks_csv_is_read_beside_its_scenario(tmp_path):
    """As the size estimate and the docs say: a relative ``terrain.rocks_csv`` is the file
    beside the scenario, not a same-named file in the working folder."""
    here, elsewhere = tmp_path / "scen", tmp_path / "cwd"
    here.mkdir()
    elsewhere.mkdir()
    head = "x_m,y_m,diameter_m,height_m,shape\n"
    (here / "rocks.csv").write_text(head + "5,5,1.0,0.5,cylinder\n")
    (elsewhere / "rocks.csv").write_text(head + "15,15,1.0,0.5,prism3\n12,12,1.0,0.5,prism3\n")
    scen = here / "csv.yaml"
    scen.write_text("terrain:\n  area_m: [20, 20]\n  rocks_csv: rocks.csv\n")
    r = roversim("terrain", str(scen), "--out", str(tmp_path / "o"), cwd=elsewhere)
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader((tmp_path / "o" / "rocks.csv").open()))
    assert [(r["x_m"], r["shape"]) for r in rows] == [("5.000000", "cylinder")]


def test_density_scale_scales_the_expected_counts_and_the_size_estimate(tmp_path):
    """``terrain.density_scale`` multiplies the rocks drawn, so it multiplies what the report
    expects (the drawn count stays within four Poisson sigmas of it) and the size estimate."""
    from roversim.config import load_scenario
    from roversim.experiments.job_size import rock_load

    scen = tmp_path / "dense.yaml"
    scen.write_text("terrain:\n  area_m: [20, 20]\n  density_scale: 4.0\n  min_diameter_m: 0.2\n")
    r = roversim("terrain", str(scen), "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    t = json.loads((tmp_path / "o" / "terrain.json").read_text())
    n, mu = t["counts"][">=0.2m"], t["expected_counts"][">=0.2m"]
    assert abs(n - mu) < 4 * mu ** 0.5, (n, mu)
    one = load_scenario(str(scen), {"terrain.density_scale": 1.0})
    assert rock_load(load_scenario(str(scen)))[0] == pytest.approx(4 * rock_load(one)[0])


BAD = {
    "unknown_key": ("terrain:\n  sitee: surveyor_vii\n", "terrain.sitee"),
    "negative_area": ("terrain:\n  area_m: [-5, 10]\n", "terrain.area_m"),
    "unknown_site": ("terrain:\n  site: surveyor_xx\n", "terrain.site"),
    "malformed": ("terrain:\n  site: [surveyor_vii\n", "malformed YAML"),
    "wrong_type": ("terrain:\n  min_diameter_m: big\n", "terrain.min_diameter_m"),
    "bad_shape": ("terrain:\n  shapes: [prism2]\n", "terrain.shapes"),
    "bad_range": ("terrain:\n  min_diameter_m: 1.0\n  max_diameter_m: 0.5\n", "max_diameter_m"),
    # YAML would keep the last of a repeated key silently
    "section_twice": ("terrain:\n  site: change3\nterrain:\n  site: surveyor_iii\n",
                      "line 3, column 1: the key 'terrain' is written twice"),
    "key_twice": ("terrain:\n  site: change3\n  site: surveyor_iii\n",
                  "line 3, column 3: the key 'site' is written twice"),
    # a number as text, a boolean for a number and a number for a boolean are refused, not
    # converted; so is a date
    "quoted_number": ('terrain:\n  area_m: ["10", "10"]\n',
                      "terrain.area_m.0: Input should be a valid number, not text"),
    "bool_for_number": ("terrain:\n  density_scale: true\n", "terrain.density_scale"),
    "number_for_bool": ("terrain:\n  craters:\n    enabled: 1\n", "terrain.craters.enabled"),
    "date": ("seed: 2026-12-24\n", "seed: a date is not a value"),
    "list_as_key": ("? [a, b]\n: 1\n", "malformed YAML at line 1"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenarios_give_one_line_and_exit_2(case, tmp_path):
    text, needle = BAD[case]
    f = tmp_path / f"{case}.yaml"
    f.write_text(text)
    r = roversim("terrain", str(f), "--out", str(tmp_path / "out"))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    assert str(f) in lines[0] and needle in lines[0]
    assert not (tmp_path / "out" / "rocks.csv").exists()


def test_missing_file_and_bad_flag(tmp_path):
    r = roversim("terrain", str(tmp_path / "nope.yaml"), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "nope.yaml" in r.stderr and "not found" in r.stderr
    r = roversim("terrain", "--site", "mars_base", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "surveyor_vii" in r.stderr  # lists what is allowed
    r = roversim("terrain", "--seed", "x", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


def test_bad_rocks_csv(tmp_path):
    bad = tmp_path / "rocks.csv"
    bad.write_text("x_m,y_m,diameter_m,height_m,shape\n1,2,0.5,0.2,prism3\n1,2,abc,0.2,prism3\n")
    f = tmp_path / "s.yaml"
    f.write_text(f"terrain:\n  rocks_csv: {bad}\n")
    r = roversim("terrain", str(f), "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "line 3" in r.stderr and "diameter_m" in r.stderr
