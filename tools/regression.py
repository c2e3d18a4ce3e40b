"""Regression digest for refactors: the same results before and after a change.

``python tools/regression.py digest OUT`` runs, with the roversim that Python imports, the
default run (seed 0), the first 300 trials of the Table 1 study, the first 4 trials of the slip
sweep and 200 steps of a seeded ``LunarNav-v0`` episode with the heuristic agent, and writes
their results to ``OUT/digest.json`` (a few minutes on 2 cores). ``python tools/regression.py
compare A/digest.json B/digest.json`` compares two digests key by key and exits 1 on a
difference. Wall times, software versions and the rover model's install path are left out,
and NaN equals NaN (JSON text equality). ``compare A B --atol X`` also accepts numbers (and
numeric strings, as CSV rows hold them) that differ by at most ``X``, for changes that reorder
floating-point sums; everything else (counts, flags, verdicts, text) must still be equal, and
the largest difference seen is printed per key. Check out the old commit in a second worktree and
point ``PYTHONPATH`` at it to make the "before" digest.
"""

from __future__ import annotations

import csv
import hashlib
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

DROP = {"timings_s", "versions", "wall_s", "steps_per_s", "realtime_factor", "urdf"}

NAV_EPISODE = r'''
import json, numpy as np, gymnasium as gym, roversim
from roversim.envs.agents import make_agent
env = gym.make("roversim/LunarNav-v0")
obs, info = env.reset(seed=7)
agent = make_agent("heuristic", env, seed=7)
rec = []
for t in range(200):
    obs, r, term, trunc, info = env.step(agent.act(obs))
    rec.append([float(r)] + [float(np.asarray(v, float).sum()) for v in obs.values()])
    if term or trunc:
        break
env.close()
print(json.dumps(rec))
'''


def clean(o: Any) -> Any:
    """Drop timings, versions and install paths, recursively."""
    if isinstance(o, dict):
        return {k: clean(v) for k, v in o.items()
                if k not in DROP and "seconds" not in k and not k.endswith("_s")}
    if isinstance(o, list):
        return [clean(v) for v in o]
    return o


def _roversim(*args: str) -> None:
    r = subprocess.run([sys.executable, "-m", "roversim", "--quiet", *args], capture_output=True,
                       text=True)
    if r.returncode not in (0, 3):
        raise SystemExit(r.stderr)


def digest(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    d: dict[str, Any] = {}
    _roversim("run", "--out", str(out / "run"))
    d["run_summary"] = clean(json.loads((out / "run" / "summary.json").read_text()))
    d["run_drive"] = clean(json.loads((out / "run" / "drive.json").read_text()))
    d["run_trajectory_sha256"] = hashlib.sha256((out / "run" / "trajectory.csv").read_bytes()).hexdigest()
    for name, scen, n in (("table1", "study_table1", 300), ("slip", "slip_sweep", 4)):
        _roversim("sweep", scen, "--trials", str(n), "--workers", "2", "--no-progress",
                  "--out", str(out / name))
        with open(out / name / "trials.csv", newline="") as f:
            rows = sorted(csv.DictReader(f), key=lambda r: int(r["trial_id"]))
        d[name + "_rows"] = [clean(r) for r in rows]
    r = subprocess.run([sys.executable, "-c", NAV_EPISODE], capture_output=True, text=True)
    if r.returncode:
        raise SystemExit(r.stderr)
    d["nav_episode"] = json.loads(r.stdout.strip().splitlines()[-1])
    (out / "digest.json").write_text(json.dumps(d, indent=1, sort_keys=True))
    print(f"{out / 'digest.json'}: {len(d['table1_rows'])} Table 1 trials, {len(d['slip_rows'])} "
          f"slip trials, {len(d['nav_episode'])} env steps")


def _num(v: Any) -> float | None:
    if isinstance(v, bool) or v is None:
        return None
    try:
        return float(v)
    except (TypeError, ValueError):
        return None


def _diff(a: Any, b: Any, atol: float) -> float | None:
    """The largest numeric difference between ``a`` and ``b`` if they agree within ``atol``
    everywhere else, else None."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return None
        parts = [_diff(a[k], b[k], atol) for k in a]
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return None
        parts = [_diff(x, y, atol) for x, y in zip(a, b)]
    elif a == b:
        return 0.0
    else:
        x, y = _num(a), _num(b)
        if x is None or y is None or isinstance(a, str) != isinstance(b, str):
            return None
        if x != x and y != y:  # NaN and NaN
            return 0.0
        d = abs(x - y)
        return d if d <= atol else None
    return None if any(p is None for p in parts) else max(parts, default=0.0)


def compare(a: Path, b: Path, atol: float = 0.0) -> int:
    da, db = (json.loads(p.read_text()) for p in (a, b))
    out: dict[str, Any] = {}
    for k in da:
        x, y = clean(da[k]), clean(db.get(k))
        if json.dumps(x, sort_keys=True) == json.dumps(y, sort_keys=True):
            out[k] = True
        elif atol > 0 and (d := _diff(x, y, atol)) is not None:
            out[k] = f"within {d:.1e}"
        else:
            out[k] = False
    print(out)
    return 0 if all(v is not False for v in out.values()) else 1


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "digest":
        digest(Path(sys.argv[2]))
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        raise SystemExit(compare(Path(sys.argv[2]), Path(sys.argv[3])))
    elif len(sys.argv) == 6 and sys.argv[1] == "compare" and sys.argv[4] == "--atol":
        try:
            atol = float(sys.argv[5])
        except ValueError:
            atol = -1.0
        if not atol >= 0.0:
            print(f"regression.py: --atol {sys.argv[5]!r}: allowed a number >= 0", file=sys.stderr)
            raise SystemExit(2)
        raise SystemExit(compare(Path(sys.argv[2]), Path(sys.argv[3]), atol))
    else:
        raise SystemExit(__doc__)
