"""comanip.kernels.warm imports every module with a compiled kernel, so a service start never
compiles one the launcher did not (comanip.kernels)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import comanip


def test_warm_imports_every_compiled_module() -> None:
    package = Path(comanip.__file__).parent
    compiled = sorted(
        f"comanip.{path.stem}"
        for path in package.glob("*.py")
        if "@nb.njit" in path.read_text(encoding="utf-8")
    )
    assert "comanip.sample_kernel" in compiled and "comanip.safety_kernel" in compiled
    script = (
        "import sys; from comanip import kernels; kernels.warm(); "
        f"missing = [m for m in {compiled!r} if m not in sys.modules]; print(missing)"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=300
    )
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
