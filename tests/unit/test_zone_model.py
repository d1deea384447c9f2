"""SPIN checks of the drop-zone lease models (models/*.pml); see docs/zone-lease.md, Model."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

MODELS = Path(__file__).resolve().parents[2] / "models"
SPIN = shutil.which("spin") or "spin"  # FileNotFoundError names it when missing
GCC = shutil.which("gcc") or "gcc"
# tests/deps.py makes sure both exist before the suite runs; without them these tests fail loudly


def _check(tmp_path: Path, model: str, defines: list[str], search: list[str]) -> str:
    for name in ("zone_lease.pml", "zone_lease_broken.pml"):
        shutil.copy(MODELS / name, tmp_path / name)
    subprocess.run([SPIN, "-a", *defines, model], cwd=tmp_path, check=True, capture_output=True, timeout=60)
    subprocess.run([GCC, "-O2", "-DSAFETY", "-DNOFAIR", *search, "-o", "pan", "pan.c"],
                   cwd=tmp_path, check=True, capture_output=True, timeout=120)
    run = subprocess.run(["./pan", "-w26", "-m500000"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=150)
    return run.stdout


def _errors(out: str) -> int:
    m = re.search(r"errors: (\d+)", out)
    assert m, out
    return int(m.group(1))


# One exhaustive run per fault kind (all three at once does not finish in minutes); epochs
# bounded to 1 and one yield per request keep each under a minute (docs/zone-lease.md, Model).
FAULTS = {
    "loss": ["-DLOSSES=1", "-DCRASHES=0", "-DCUTS=0"],
    "crash": ["-DLOSSES=0", "-DCRASHES=1", "-DCUTS=0"],
    "partition": ["-DLOSSES=0", "-DCRASHES=0", "-DCUTS=1"],
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_good_model_mutual_exclusion_and_no_deadlock(tmp_path: Path, fault: str) -> None:
    out = _check(tmp_path, "zone_lease.pml", ["-DEMAX=1", "-DYMAX=1", *FAULTS[fault]],
                 [])  # plain hashing: 18 s where -DCOLLAPSE took 28 (memory is not short)
    assert _errors(out) == 0, out
    assert "Search not completed" not in out and "max search depth too small" not in out, out
    assert "invalid end states\t+" in out, out  # deadlocks were looked for


def test_broken_model_is_rejected(tmp_path: Path) -> None:
    out = _check(tmp_path, "zone_lease_broken.pml", [], ["-DBFS"])
    assert _errors(out) >= 1, out
    assert "assertion violated (inside==0)" in out, out
    assert (tmp_path / "zone_lease_broken.pml.trail").exists()
