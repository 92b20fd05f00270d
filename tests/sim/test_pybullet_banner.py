import subprocess
import sys

import pytest


@pytest.mark.parametrize("module", ["romannet.sim.workbench", "romannet.tasks"])
def test_importing_the_package_prints_no_pybullet_banner(module):
    # A fresh interpreter: the banner is printed once, by the C extension, at the first import of pybullet. The
    # Python prints around the import check that the streams still work and lose nothing written before it.
    code = f"import sys; print('before'); print('err', file=sys.stderr); import {module}; print('after')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert done.stdout == "before\nafter\n" and done.stderr == "err\n"
