import os
import subprocess
import sys


def test_numba_cache_is_keyed_even_when_numba_is_imported_first():
    # numba reads NUMBA_CACHE_DIR when it is imported; a script importing it before simrt
    # must still get the cache keyed by simrt's sources, not numba's __pycache__ default
    # (which misses changes in the kernels a cached function calls)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    code = ("import numba, numba.core.config as c, simrt, os; "
            "print(c.CACHE_DIR == os.environ['NUMBA_CACHE_DIR'] != '')")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    assert out.stdout.strip() == "True"
