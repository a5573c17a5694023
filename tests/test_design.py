"""Board design and the height objective: the symbolic board is the model's
board, the design rules hold, and bad design input is refused."""

import casadi as ca
import numpy as np
import pytest

from ollie_env.model import SkaterParams
from tests.helpers import RIGID_WHEELS
from trajopt.cli import main
from trajopt.formulation.design import DESIGN_BOUNDS, BoardDesign, parse_design
from trajopt.formulation.dynamics import eom_functions
from trajopt.formulation.impact import contact_rows
from trajopt.formulation.problem import build_node_functions, transcribe
from trajopt.formulation.settings import ProblemSettings

P = SkaterParams(**RIGID_WHEELS)  # --design takes rigid wheels
Q = np.array([0.3, 0.15, 0.2, 0.25, 0.85, 0.05, 1.5, -0.2, 0.2, 0.3, 0.1])
DQ = np.linspace(-1.0, 1.0, 11)


def test_symbolic_board_is_the_models_board_at_any_geometry():
    """The functions built on design symbols, evaluated at a board's values,
    equal the functions of a SkaterParams with that board."""
    design = BoardDesign(P, ("deck_length", "wheelbase", "ground_clearance"))
    values = np.array([0.86, 0.38, 0.1])
    board = design.params(values)
    assert board.deck_length == 0.86 and board.wheelbase == 0.38
    mass_sym = eom_functions(design.sx)["mass_matrix"](Q, values)
    assert np.allclose(
        np.asarray(mass_sym), np.asarray(eom_functions(board)["mass_matrix"](Q)), atol=1e-12
    )
    rows_sym = contact_rows(design.sx)(Q, values)
    rows = contact_rows(board)(Q)
    for a, b in zip(rows_sym, rows):
        assert np.allclose(np.asarray(a), np.asarray(b), atol=1e-12)
    geo_sym = build_node_functions(design.sx).geometry(Q, DQ, values)
    geo = build_node_functions(board).geometry(Q, DQ)
    for a, b in zip(geo_sym, geo):
        assert np.allclose(np.asarray(a), np.asarray(b), atol=1e-12)
    # and they differ from the base board's: the geometry really enters
    assert not np.allclose(np.asarray(rows[0]), np.asarray(contact_rows(P)(Q)[0]))


def test_deck_keeps_its_mass_per_metre_and_trucks_add_inertia():
    design = BoardDesign(P, ("deck_length",))
    longer = design.params(np.array([0.9]))
    assert longer.deck_mass == pytest.approx(P.deck_mass * 0.9 / P.deck_length)
    trucks = P.replace(truck_mass=0.4)
    assert trucks.board_mass == pytest.approx(P.deck_mass + 0.8)
    expected = P.deck_mass * P.deck_length**2 / 12 + 2 * 0.4 * (P.wheelbase / 2) ** 2
    assert trucks.board_inertia == pytest.approx(expected)
    assert trucks.body_masses()[0] == trucks.board_mass
    assert trucks.body_inertias()[0] == trucks.board_inertia


def test_design_problem_has_bounded_variables_and_the_overhang_rule():
    s = ProblemSettings(objective="height", design="deck_length,wheelbase")
    prob = transcribe(P, s)
    block = prob.variables.blocks["design"]
    assert block.lower.ravel().tolist() == [DESIGN_BOUNDS["deck_length"][0], 0.33]
    assert block.upper.ravel().tolist() == [DESIGN_BOUNDS["deck_length"][1], 0.55]
    names = [g[0] for g in prob.constraints.groups]
    assert "design_overhang" in names and "wheel_peak_below" in names
    assert "design" not in transcribe(P, ProblemSettings()).variables.blocks
    with pytest.raises(ValueError, match="compliant wheels"):
        transcribe(SkaterParams(), s)  # the default board's wheels are springs


@pytest.mark.parametrize(
    "text,needle",
    [("rider_mass", "not board geometry"), ("torso_mass", "rider or model"), ("tail", "unknown")],
)
def test_design_keys_must_be_geometry(text, needle):
    with pytest.raises(ValueError, match=needle):
        parse_design(text)


def test_height_objective_needs_a_peak_node():
    with pytest.raises(ValueError, match="peak_node"):
        ProblemSettings(objective="height", peak_node=None, min_wheel_height=None)


def test_cli_refuses_a_design_key_that_is_not_geometry(tmp_path, capsys):
    out = tmp_path / "r.npz"
    code = main(
        ["solve", "SO", "--out", str(out), "--quiet", "--design", "deck_length,foot_friction"]
    )
    assert code == 2
    assert "foot_friction" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_design_symbols_stay_out_of_the_fixed_board_functions():
    fn = build_node_functions(P)
    assert fn.geometry.n_in() == 2 and fn.eom.n_in() == 8
    assert isinstance(fn.geometry, ca.Function)
