"""A real standing-ollie solve from a cold start (the README's main job)."""

import numpy as np
import pytest

from ollie_env import metrics
from ollie_env.reference import ReferenceMotion
from trajopt.cli import main
from trajopt.outputs.audit import audit


@pytest.fixture(scope="module")
def solved_so(tmp_path_factory):
    folder = tmp_path_factory.mktemp("so")
    out = folder / "so.npz"
    code = main(["solve", "SO", "--out", str(out), "--quiet", "--figures", str(folder / "fig")])
    return code, out, folder


def test_cold_start_solves_the_standing_ollie(solved_so):
    code, out, _ = solved_so
    assert code == 0, "SO did not solve from the default guess"
    ref = ReferenceMotion.load(out)
    solver = ref.meta["solver"]
    assert solver["solved"] and solver["J_P"] < 1e-6
    assert all(solver["facts"].values())
    assert audit(ref).passed, audit(ref).failures
    assert metrics.peak_wheel_height(ref) >= 0.5 - 1e-3
    assert metrics.airtime(ref) > 0.1


def test_solve_writes_figures(solved_so):
    _, _, folder = solved_so
    pngs = sorted((folder / "fig").glob("*.png"))
    assert len(pngs) >= 4 and all(p.stat().st_size > 10_000 for p in pngs)
    assert (folder / "fig" / "so.gif").stat().st_size > 10_000


def test_warm_start_on_more_nodes(solved_so, tmp_path):
    code, out, _ = solved_so
    if code != 0:
        pytest.skip("no SO solution to warm-start from")
    target = tmp_path / "so70.npz"
    code = main(
        ["solve", "SO", "--nodes", "70", "--warm-start", str(out), "--out", str(target), "--quiet"]
    )
    assert code == 0, "the 70-node problem did not solve from the 60-node solution"
    ref = ReferenceMotion.load(target)
    assert ref.nodes == 70 and audit(ref).passed
    assert ref.meta["solver"]["solved"] and all(ref.meta["solver"]["facts"].values())
    assert np.isfinite(ReferenceMotion.load(out)["q"]).all()
