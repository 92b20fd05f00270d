"""The benchmark scripts import against the package as it is (they are run by hand, so nothing else would notice
an API they use going away)."""

import importlib
import pkgutil
from pathlib import Path

import pytest

import benchmarks

MODULES = sorted(info.name for info in pkgutil.walk_packages([str(Path(benchmarks.__file__).parent)], "benchmarks.")
                 if not info.ispkg)


def test_every_kind_has_its_scripts():
    assert {name.split(".")[1] for name in MODULES} >= {"timings", "experiments", "diagnostics", "reporting"}


@pytest.mark.parametrize("name", MODULES)
def test_the_benchmark_imports(name):
    try:
        importlib.import_module(name)
    except ModuleNotFoundError as missing:
        if missing.name == "matplotlib":  # the plots' optional extra (pip install -e ".[bench]")
            pytest.skip("matplotlib is not installed")
        raise
