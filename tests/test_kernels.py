"""comanip.kernels.warm imports every module with a compiled kernel, so a service start never
compiles one the launcher did not (comanip.kernels)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import comanip.services as services

import comanip


def _compiled(package: Path, prefix: str) -> list[str]:
    return [
        prefix + ".".join(path.relative_to(package).with_suffix("").parts)
        for path in package.rglob("*.py")
        if "@nb.njit" in path.read_text(encoding="utf-8")
    ]


def test_warm_imports_every_compiled_module() -> None:
    compiled = sorted(
        _compiled(Path(comanip.__file__).parent, "comanip.")
        + _compiled(Path(services.__file__).parent, "comanip.services.")
    )
    assert "comanip.sample_kernel" in compiled and "comanip.services.sim.kernel" in compiled
    script = (
        "import sys; from comanip.services.runtime.kernels import warm_kernels; warm_kernels(); "
        f"missing = [m for m in {compiled!r} if m not in sys.modules]; print(missing)"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=300
    )
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
