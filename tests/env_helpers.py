"""Helpers shared by the navigation environment tests."""

from __future__ import annotations


def rocks_csv(tmp_path, rocks) -> str:
    """A rock list (x, y, diameter, height, shape per rock) written as ``terrain.rocks_csv``."""
    path = tmp_path / "rocks.csv"
    lines = ["x_m,y_m,diameter_m,height_m,shape"]
    lines += [",".join(str(r[k]) for k in ("x", "y", "d", "h", "shape")) for r in rocks]
    path.write_text("\n".join(lines) + "\n")
    return str(path)
