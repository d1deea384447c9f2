"""SPIN checks of the drop-zone lease models (models/*.pml); see docs/zone-lease.md, Model."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

MODELS = Path(__file__).resolve().parents[2] / "models"
SPIN = shutil.which("spin")
GCC = shutil.which("gcc")
pytestmark = pytest.mark.skipif(SPIN is None or GCC is None, reason="spin (Debian package) or gcc not on PATH")


def _check(tmp_path: Path, model: str, defines: list[str]) -> str:
    for name in ("zone_lease.pml", "zone_lease_broken.pml"):
        shutil.copy(MODELS / name, tmp_path / name)
    subprocess.run([SPIN, "-a", *defines, model], cwd=tmp_path, check=True, capture_output=True, timeout=60)
    subprocess.run([GCC, "-O2", "-DBFS", "-DSAFETY", "-DNOFAIR", "-o", "pan", "pan.c"], cwd=tmp_path,
                   check=True, capture_output=True, timeout=120)
    run = subprocess.run(["./pan", "-w24"], cwd=tmp_path, capture_output=True, text=True, timeout=90)
    return run.stdout


def _errors(out: str) -> int:
    m = re.search(r"errors: (\d+)", out)
    assert m, out
    return int(m.group(1))


@pytest.mark.xfail(strict=True, reason="protocol bug found by SPIN: a grant answering a round sent "
                   "before Yielded is still counted (docs/zone-lease.md, Model)")
def test_good_model_mutual_exclusion(tmp_path: Path) -> None:
    out = _check(tmp_path, "zone_lease.pml", ["-DLOSSES=0", "-DCRASHES=0", "-DCUTS=0"])
    assert _errors(out) == 0, out


def test_broken_model_is_rejected(tmp_path: Path) -> None:
    out = _check(tmp_path, "zone_lease_broken.pml", [])
    assert _errors(out) >= 1, out
    assert "assertion violated (inside==0)" in out, out
    assert (tmp_path / "zone_lease_broken.pml.trail").exists()
