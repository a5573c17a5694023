"""Ollie-v0 over a set of references: drawing, parameters in the observation,
determinism, the Gymnasium contract and bad input."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ollie_env  # noqa: F401  (registers Ollie-v0)
from ollie_env.env import OllieEnv
from ollie_env.multi_reference import MultiReferenceOllieEnv, resolve_references
from ollie_env.reference import ReferenceMotion, shipped_reference_path


@pytest.fixture(scope="module")
def rider_set(tmp_path_factory):
    """The shipped SO reference for a light, a medium and a heavy rider: the
    motion is the same, the params (so the simulated bodies) differ."""
    folder = tmp_path_factory.mktemp("riders")
    for scale, name in ((0.8, "light"), (1.0, "medium"), (1.25, "heavy")):
        ref = ReferenceMotion.load(shipped_reference_path("SO"))
        for key in ("torso_mass", "pelvis_mass", "upper_leg_mass", "lower_leg_mass"):
            ref.meta["params"][key] *= scale
        ref.save(folder / f"so_{name}.npz")
    return folder


def test_a_single_reference_is_still_the_plain_env():
    assert type(gym.make("Ollie-v0").unwrapped) is OllieEnv


def test_a_glob_gives_a_set_whose_observation_carries_the_rider_mass(rider_set):
    env = gym.make("Ollie-v0", reference=str(rider_set / "so_*.npz"))
    multi = env.unwrapped
    assert isinstance(multi, MultiReferenceOllieEnv)
    assert multi.feature_names == ["rider_mass"]
    lo, hi = multi.bounds["rider_mass"]
    assert (lo, hi) == pytest.approx((0.8 * 73.0, 1.25 * 73.0))
    assert env.observation_space.shape == (51,)
    seen = {}
    for seed in range(12):
        obs, info = env.reset(seed=seed)
        name = info["reference"]
        # the simulator's rider is the drawn reference's
        assert multi.current.params.rider_mass == pytest.approx(
            73.0 * {"so_light.npz": 0.8, "so_medium.npz": 1.0, "so_heavy.npz": 1.25}[name]
        )
        seen[name] = obs[-1]
    assert set(seen) == {"so_light.npz", "so_medium.npz", "so_heavy.npz"}
    assert seen["so_light.npz"] == pytest.approx(-1.0) and seen["so_heavy.npz"] == pytest.approx(1)


def test_the_set_passes_the_env_checker_without_warnings(rider_set):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make("Ollie-v0", reference=rider_set)
        check_env(env.unwrapped, skip_render_check=True)


def test_a_fixed_seed_gives_identical_episodes(rider_set):
    def episode(seed):
        env = gym.make("Ollie-v0", reference=rider_set, init_noise=0.5)
        obs, info = env.reset(seed=seed)
        rows = [obs]
        for _ in range(15):
            obs, reward, term, trunc, _ = env.step(np.full(5, 0.1, dtype=np.float32))
            rows.append(np.append(obs, reward))
            if term or trunc:
                break
        return info["reference"], rows

    name_a, a = episode(7)
    name_b, b = episode(7)
    assert name_a == name_b
    assert all(np.array_equal(x, y) for x, y in zip(a, b))


def test_param_bounds_fix_the_features_for_a_held_out_reference(rider_set):
    env = gym.make(
        "Ollie-v0", reference=rider_set / "so_medium.npz", param_bounds={"rider_mass": (55, 95)}
    )
    assert isinstance(env.unwrapped, MultiReferenceOllieEnv)
    obs, _ = env.reset(seed=0)
    assert obs[-1] == pytest.approx((2 * 73.0 - 55 - 95) / 40)
    obs, _ = env.reset(seed=0, options={"reference": 0, "node": 5})
    assert env.unwrapped.current.node == 5


def test_bad_sets_are_clear_errors(tmp_path, rider_set):
    with pytest.raises(FileNotFoundError, match="matches no file"):
        resolve_references(str(tmp_path / "nothing_*.npz"))
    with pytest.raises(FileNotFoundError, match="no .npz"):
        resolve_references(tmp_path)
    with pytest.raises(ValueError, match="empty"):
        resolve_references([])
    with pytest.raises(KeyError, match="colour"):
        gym.make("Ollie-v0", reference=rider_set, param_bounds={"colour": (0, 1)})
    with pytest.raises(ValueError, match="lo < hi"):
        gym.make("Ollie-v0", reference=rider_set, param_bounds={"rider_mass": (95, 55)})
    env = gym.make("Ollie-v0", reference=rider_set)
    with pytest.raises(ValueError, match="reference"):
        env.reset(options={"reference": 3})
