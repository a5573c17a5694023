"""A reference records the machine and the versions behind its round-off."""

import json
import subprocess
import sys

import numpy as np
import pytest

from tests.helpers import sketch_reference
from trajopt.outputs.provenance import PACKAGES, platform_record


def test_a_written_reference_records_its_platform(tmp_path):
    ref = sketch_reference("SO")
    path = tmp_path / "so.npz"
    ref.save(path)
    from ollie_env.reference import ReferenceMotion

    record = ReferenceMotion.load(path).meta["platform"]
    assert record["python"].count(".") == 2
    assert set(record["packages"]) == set(PACKAGES)
    assert record["packages"]["numpy"] == np.__version__
    assert record["cpu"] and record["machine"]


def test_the_record_names_the_blas_kernels_and_the_round_off_variables():
    """Run in a child with OPENBLAS_CORETYPE set: the record must show both the
    variable and the kernels OpenBLAS then chose."""
    if platform_record()["numpy_blas"].get("internal_api") != "openblas":
        pytest.skip("NumPy is not linked to OpenBLAS here")
    if platform_record()["machine"] not in ("x86_64", "AMD64"):
        pytest.skip("the core type below is an x86-64 one")
    code = (
        "import json; from trajopt.outputs.provenance import platform_record;"
        "print(json.dumps(platform_record()))"
    )
    env = {"OPENBLAS_CORETYPE": "Sandybridge", "PATH": ""}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    record = json.loads(out.stdout)
    assert record["environment"] == {"OPENBLAS_CORETYPE": "Sandybridge"}
    assert record["numpy_blas"]["architecture"].lower() == "sandybridge"
