"""Figures and summary from shipped references, headless."""

import re

import matplotlib
import numpy as np
import pytest

from ollie_env.reference import ReferenceMotion, shipped_reference_path
from trajopt.cli import main
from trajopt.outputs.report import write_report

matplotlib.use("Agg")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    refs = []
    for m in ("SO", "RO", "OD", "OU"):
        try:
            refs.append(ReferenceMotion.load(shipped_reference_path(m)))
        except FileNotFoundError:
            continue
    if not refs:
        pytest.skip("no shipped references")
    folder = tmp_path_factory.mktemp("report")
    written = write_report(refs, folder, animation=True)
    return refs, folder, written


def test_every_figure_is_a_real_image(report):
    refs, folder, written = report
    pngs = [p for p in written if p.suffix == ".png"]
    assert len(pngs) == 4 * len(refs) + 1
    for p in pngs:
        data = p.read_bytes()
        assert data.startswith(PNG_MAGIC) and len(data) > 15_000, p
    for ref in refs:
        gif = folder / f"{ref.manoeuvre.lower()}.gif"
        assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a") and gif.stat().st_size > 20_000


def _independent_peaks(ref):
    """Peak GRFs straight from the arrays, without ollie_env.metrics."""
    names = ref["contact_names"].tolist()
    wheels = [names.index("back_wheel"), names.index("front_wheel")]
    rider_mass = sum(m for n, m in zip(ref["body_names"], ref["body_mass"]) if n != "board")
    grf = ref["contact_force"][:, wheels, 1].sum(axis=1) / (rider_mass * 9.81)
    up = (ref["contact_gap"][:, wheels] > 1e-3).all(axis=1)
    first_air = int(np.argmax(up))
    end = int(ref["impact_nodes"][0]) if ref["impact_nodes"].size else first_air - 1
    touchdown = first_air + int(np.argmax(~up[first_air:]))
    return grf[: end + 1].max(), grf[max(touchdown - 1, end + 1) :].max()


def test_summary_grf_numbers_match_an_independent_computation(report):
    refs, folder, _ = report
    text = (folder / "summary.md").read_text()
    for ref in refs:
        takeoff, landing = _independent_peaks(ref)
        for phase, value in (("takeoff", takeoff), ("landing", landing)):
            match = re.search(rf"\| {ref.manoeuvre} \| {phase} \| ([0-9.]+) \|", text)
            assert match, f"no {phase} row for {ref.manoeuvre}"
            assert float(match.group(1)) == pytest.approx(value, abs=0.006)
    assert "Frederick" in text  # the literature is cited


def test_report_of_a_reference_missing_an_array(tmp_path, capsys):
    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    path = ref.save(tmp_path / "so.npz")
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files if k != "contact_gap"}
    np.savez(path, **arrays)
    assert main(["report", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "contact_gap" in capsys.readouterr().err
