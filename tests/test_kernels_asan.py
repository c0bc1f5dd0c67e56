"""The C kernels under AddressSanitizer: no out-of-bounds access on small and edge-case
sizes (an overflow of a kernel corrupts the heap silently and crashes later, at a free
or at exit, far from its cause).  tests/asan_kernels.py rebuilds every ctypes kernel
with -fsanitize=address and calls it through casshell's wrappers in a subprocess with
libasan preloaded."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def _libasan() -> str | None:
    cc = shutil.which("gcc")
    if cc is None:
        return None
    probe = subprocess.run([cc, "-print-file-name=libasan.so"], capture_output=True, text=True)
    path = probe.stdout.strip()
    return path if os.path.isabs(path) and os.path.exists(path) else None


def test_c_kernels_stay_in_bounds(tmp_path):
    libasan = _libasan()
    if libasan is None or os.environ.get("CASSHELL_JIT", "1") == "0":
        pytest.skip("needs gcc with AddressSanitizer (libasan)")
    env = {**os.environ, "LD_PRELOAD": libasan, "ASAN_OPTIONS": "detect_leaks=0",
           "CASSHELL_CACHE": str(tmp_path / "cache"),
           "PYTHONPATH": os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, str(HERE / "asan_kernels.py")], env=env,
                         capture_output=True, text=True, timeout=600)
    assert "AddressSanitizer" not in out.stderr, out.stderr[-3000:]
    assert out.returncode == 0, out.stderr[-3000:]
    assert "kernels ok" in out.stdout
