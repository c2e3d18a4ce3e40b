"""The import graph: no module reaches itself through its imports (every import, also inside
functions, as grimp reads them from the source), and the layering contract of pyproject.toml
holds (``lint-imports``; also run by ``.ci/run``)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

grimp = pytest.importorskip("grimp")

ROOT = Path(__file__).resolve().parent.parent


def test_no_import_cycles():
    g = grimp.build_graph("roversim")
    cycles = []
    for a in sorted(g.modules):
        for b in sorted(g.find_modules_directly_imported_by(a)):
            if b == "roversim" or a == "roversim":
                continue  # the package's __init__ registers the Gymnasium ids only
            chain = g.find_shortest_chain(importer=b, imported=a)
            if chain:
                cycles.append(" -> ".join((a,) + tuple(chain)))
    assert not cycles, "import cycles:\n" + "\n".join(cycles[:20])


def test_the_layering_contract_holds():
    exe = Path(sys.executable).parent / "lint-imports"
    if not exe.exists():
        exe = shutil.which("lint-imports")
    if exe is None:
        pytest.skip("import-linter is not installed")
    r = subprocess.run([str(exe)], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:]
