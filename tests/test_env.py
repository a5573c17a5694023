"""Ollie-v0: the Gymnasium contract, determinism, reward alignment, rendering, bad input."""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ollie_env
from ollie_env.env import OllieEnv
from ollie_env.reference import ReferenceError, ReferenceMotion, shipped_reference_path
from ollie_env.replay import TrackingGains, replay
from ollie_env.sim import SimConfig

MANOEUVRES = ("SO", "RO", "OD", "OU")


def effort_action(env: OllieEnv, u: np.ndarray) -> np.ndarray:
    """The effort-mode action that applies efforts ``u`` [SI]."""
    return (2 * u - (env.effort_low + env.effort_high)) / (env.effort_high - env.effort_low)


@pytest.mark.parametrize("manoeuvre", MANOEUVRES)
@pytest.mark.parametrize("action_mode", ("pd", "effort"))
def test_env_checkers_pass_without_warnings(manoeuvre, action_mode):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gym.make("Ollie-v0", manoeuvre=manoeuvre, action_mode=action_mode)
        check_env(env.unwrapped)
        sb3_checker.check_env(env)
    assert [str(w.message) for w in caught] == []


def test_registered_without_a_time_limit_the_reference_sets_the_length():
    env = gym.make("Ollie-v0")
    assert env.spec.max_episode_steps is None
    for manoeuvre in MANOEUVRES:
        ref = ReferenceMotion.load(shipped_reference_path(manoeuvre))
        assert ref.nodes - 1 == ollie_env.REFERENCE_STEPS


def _resampled(ref: ReferenceMotion, nodes: int) -> ReferenceMotion:
    """The reference on ``nodes`` evenly spaced nodes (every node array interpolated)."""
    import dataclasses

    times = np.linspace(ref["t"][0], ref["t"][-1], nodes)
    arrays = dict(ref.arrays)
    for name, value in ref.arrays.items():
        if value.ndim and value.shape[0] == ref.nodes and value.dtype.kind == "f":
            arrays[name] = ref.interpolate(times, name)
    arrays["impact_nodes"] = np.round(ref["impact_nodes"] * (nodes - 1) / (ref.nodes - 1)).astype(
        np.int64
    )
    return dataclasses.replace(ref, arrays=arrays)


def test_a_longer_reference_plays_to_its_end_and_reports_success():
    ref = _resampled(ReferenceMotion.load(shipped_reference_path("OD")), 80)
    env = gym.make("Ollie-v0", reference=ref, reference_state_init=False, early_termination=False)
    env.reset(seed=0)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(5))
        steps += 1
        done = terminated or truncated
    assert steps == 79 and truncated
    assert "is_success" in info


def test_step_after_the_end_needs_a_reset():
    env = gym.make("Ollie-v0", reference_state_init=False, early_termination=False)
    env.reset(seed=0)
    for _ in range(ollie_env.REFERENCE_STEPS):
        env.step(np.zeros(5))
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        env.step(np.zeros(5))
    env.reset(seed=1)
    env.step(np.zeros(5))  # fine again


def test_unknown_reset_options_are_refused():
    env = gym.make("Ollie-v0")
    with pytest.raises(ValueError, match="unknown reset option.*nod"):
        env.reset(seed=0, options={"nod": 3})
    env.reset(seed=0, options={"node": 3})


def rollout(seed: int, actions: np.ndarray, **kwargs):
    env = gym.make("Ollie-v0", obs_noise=0.01, init_noise=0.1, **kwargs)
    obs, info = env.reset(seed=seed)
    observations, rewards = [obs], []
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), np.array(rewards), info["node"]


def test_same_seed_same_actions_is_identical():
    actions = np.random.default_rng(3).uniform(-1, 1, (30, 5))
    obs_a, rew_a, node_a = rollout(7, actions)
    obs_b, rew_b, node_b = rollout(7, actions)
    assert node_a == node_b
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)


def test_different_seeds_start_at_different_nodes():
    env = gym.make("Ollie-v0")
    nodes = {env.reset(seed=seed)[1]["node"] for seed in range(10)}
    assert len(nodes) >= 5
    env = gym.make("Ollie-v0", reference_state_init=False)
    assert {env.reset(seed=seed)[1]["node"] for seed in range(5)} == {0}


def test_async_vector_env_runs():
    envs = gym.make_vec("Ollie-v0", num_envs=2, vectorization_mode="async")
    try:
        obs, _ = envs.reset(seed=0)
        assert obs.shape == (2, 50)
        for _ in range(5):
            obs, reward, terminated, truncated, _ = envs.step(envs.action_space.sample())
        assert reward.shape == (2,) and np.all(np.isfinite(reward))
    finally:
        envs.close()


@pytest.mark.parametrize("manoeuvre", MANOEUVRES)
def test_reward_is_aligned_with_the_reference(manoeuvre):
    """The reference's own efforts / joint targets earn more than random actions.

    Over the first 5 steps (0.05 s): open loop, OU's own efforts make the feet
    slip on the deck after that (the simulator check's known OU mismatch).
    """
    steps = 5
    env = gym.make(
        "Ollie-v0", manoeuvre=manoeuvre, action_mode="effort", reference_state_init=False
    )
    inner = env.unwrapped
    env.reset(seed=0)
    own_efforts = [env.step(effort_action(inner, inner.ref_u[k]))[1] for k in range(steps)]
    env = gym.make("Ollie-v0", manoeuvre=manoeuvre, reference_state_init=False)
    env.reset(seed=0)
    own_targets = [env.step(np.zeros(5))[1] for _ in range(steps)]
    env = gym.make(
        "Ollie-v0", manoeuvre=manoeuvre, action_mode="effort", reference_state_init=False
    )
    env.reset(seed=0)
    env.action_space.seed(0)
    random = [env.step(env.action_space.sample())[1] for _ in range(steps)]
    assert np.mean(own_efforts) > 0.9
    assert np.mean(own_targets) > 0.9
    assert np.mean(random) < np.mean(own_efforts) - 0.2


def test_reward_terms_are_reported_and_weighted():
    env = gym.make("Ollie-v0", reference_state_init=False)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.full(5, 0.7))
    terms = info["reward_terms"]
    weights = env.unwrapped.reward_weights
    assert set(terms) == set(weights)
    assert all(0.0 <= v <= 1.0 for v in terms.values())
    assert reward == pytest.approx(sum(weights[k] * terms[k] for k in terms))
    assert reward < 0.99  # a large target offset costs reward


def test_zero_pd_action_with_feedforward_is_the_tracking_replay():
    """The environment and ``trajopt check``'s tracking replay apply the same control.

    On OD, which control-rate PD tracking lands (the test of the outcome) with
    the hinge damping training uses (ppo.yaml).
    """
    ref = ReferenceMotion.load(shipped_reference_path("OD"))
    config = SimConfig()
    gains = TrackingGains(hinge_kd=10.0)
    run = replay(ref, gains, config)
    env = gym.make(
        "Ollie-v0",
        manoeuvre="OD",
        reference_state_init=False,
        early_termination=False,
        sim_config=config,
        gains=gains,
    )
    env.reset(seed=0)
    board = [env.unwrapped.sim.bodies["board"].position]
    for _ in range(ref.nodes - 1):
        *_, truncated, info = env.step(np.zeros(5))
        board.append(env.unwrapped.sim.bodies["board"].position)
    np.testing.assert_allclose(np.array(board), run.body_pos[:, 0], atol=1e-12)
    assert truncated
    assert info["is_success"] is True and info["ollie"]["landed"]


def test_effort_reach_lets_pd_targets_alone_carry_the_feedforward():
    """With ``pd_range="effort"`` a PD-only action can express the reference's efforts.

    The action ``u_ref / (kp * reach)`` without feedforward replays what the zero
    action does with it; at the default reach the same action leaves [-1, 1]
    already at standing (about 500 N per leg against kp * 0.1 m = 300 N).
    """

    def board_path(feedforward: bool, pd_range=None) -> np.ndarray:
        env = gym.make(
            "Ollie-v0",
            manoeuvre="OD",
            feedforward=feedforward,
            pd_range=pd_range,
            reference_state_init=False,
            early_termination=False,
        )
        inner = env.unwrapped
        env.reset(seed=0)
        path = [inner.sim.bodies["board"].position]
        for k in range(inner.reference.nodes - 1):
            action = np.zeros(5) if feedforward else inner.ref_u[k] / (inner.kp * inner.pd_range)
            assert np.all(np.abs(action) <= 1.0)
            env.step(action)
            path.append(inner.sim.bodies["board"].position)
        return np.array(path)

    np.testing.assert_allclose(board_path(False, "effort"), board_path(True), atol=1e-6)
    inner = gym.make("Ollie-v0", manoeuvre="OD", feedforward=False).unwrapped
    assert np.max(np.abs(inner.ref_u[0] / (inner.kp * inner.pd_range))) > 1.0
    wide = gym.make("Ollie-v0", manoeuvre="OD", pd_range="effort").unwrapped
    np.testing.assert_allclose(wide.kp * wide.pd_range, wide.effort_high)


def test_a_fall_terminates_the_episode():
    env = gym.make("Ollie-v0", action_mode="effort", reference_state_init=False)
    env.reset(seed=0)
    action = np.array([1.0, 1.0, -1.0, -1.0, -1.0])
    for _ in range(60):
        _, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["termination"] in ("pelvis too low", "torso tilted past limit", "lost the board")
    assert info["is_success"] is False


def test_a_rider_leaning_as_far_as_the_reference_has_not_fallen(tmp_path):
    """The torso's fall limit is 60 deg, or 15 deg past the reference's own
    largest tilt where that is more: a reference that starts bent over does
    not end its episodes at the first step."""
    ref = ReferenceMotion.load(shipped_reference_path("SO"))
    upright = gym.make("Ollie-v0", reference=ref).unwrapped
    assert upright.max_torso_tilt == pytest.approx(np.radians(60.0))
    arrays = dict(ref.arrays)
    torso = ref.body("torso")
    arrays["body_angle"] = ref["body_angle"].copy()
    arrays["body_angle"][:, torso] = np.pi / 2 + np.radians(-70.0)  # bent 70 deg throughout
    bent = dataclasses.replace(ref, arrays=arrays)
    env = gym.make("Ollie-v0", reference=bent, reference_state_init=False)
    assert env.unwrapped.max_torso_tilt == pytest.approx(np.radians(85.0))
    env.reset(seed=0)
    # the shipped OU starts bent about 60.5 deg: under a plain 60 deg limit it fell at once
    ou = gym.make("Ollie-v0", manoeuvre="OU", reference_state_init=False)
    ou.reset(seed=0)
    for _ in range(3):
        _, _, terminated, _, info = ou.step(np.zeros(ou.action_space.shape))
        assert info.get("termination") != "torso tilted past limit"


def test_no_early_termination_runs_to_the_end():
    env = gym.make(
        "Ollie-v0", action_mode="effort", reference_state_init=False, early_termination=False
    )
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        _, _, terminated, truncated, _ = env.step(np.array([1.0, 1.0, -1.0, -1.0, -1.0]))
        if terminated or truncated:
            break
    assert truncated and not terminated and steps == ollie_env.REFERENCE_STEPS


def test_rgb_frames_show_the_scene_and_write_a_gif(tmp_path):
    env = gym.make("Ollie-v0", render_mode="rgb_array", reference_state_init=False)
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(3):
        env.step(np.zeros(5))
        frames.append(env.render())
    frame = frames[-1]
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 4  # sky, ground, body, board, ghost
    path = tmp_path / "episode.gif"
    iio.imwrite(path, frames, duration=20, loop=0)
    assert iio.imread(path).shape[0] == len(frames)


def test_observation_layout_matches_the_docstring():
    env = gym.make("Ollie-v0", reference_state_init=False)
    obs, _ = env.reset(seed=0)
    inner = env.unwrapped
    assert obs.shape == (50,)
    np.testing.assert_allclose(obs[11:16], inner.ref_q[0], atol=1e-6)  # joints
    np.testing.assert_array_equal(obs[27:32], [1, 1, 0, 1, 1])  # wheels and feet touch
    np.testing.assert_allclose(obs[32:34], [0.0, 1.0], atol=1e-7)  # phase 0
    np.testing.assert_allclose(obs[34:39], inner.ref_q[1], atol=1e-6)  # target 1 ahead
    board_pos, board_angle = inner.ref_pos[0, 0], inner.ref_angle[0, 0]  # the start is the ref
    np.testing.assert_allclose(obs[39:41], inner.ref_pos[1, 0] - board_pos, atol=1e-6)
    np.testing.assert_allclose(obs[41], inner.ref_angle[1, 0] - board_angle, atol=1e-6)
    np.testing.assert_allclose(obs[42:47], inner.ref_q[3], atol=1e-6)  # target 3 ahead
    np.testing.assert_allclose(obs[47:49], inner.ref_pos[3, 0] - board_pos, atol=1e-6)
    assert obs[25] == 5.0 and obs[26] == 0.0  # flat ground
    od = gym.make("Ollie-v0", manoeuvre="OD", reference_state_init=False)
    obs, _ = od.reset(seed=0)
    ground = od.unwrapped.ground
    assert obs[25] == pytest.approx(ground.edge_x - od.unwrapped.ref_pos[0, 0, 0], abs=1e-6)
    assert obs[26] == pytest.approx(-ground.height)  # a step down


def test_unknown_manoeuvre_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown manoeuvre 'XX'"):
        gym.make("Ollie-v0", manoeuvre="XX")


def test_reference_missing_an_array_is_a_clear_error(tmp_path):
    src = np.load(shipped_reference_path("SO"))
    arrays = {k: src[k] for k in src.files if k != "contact_gap"}
    path = tmp_path / "broken.npz"
    np.savez(path, **arrays)
    with pytest.raises(ReferenceError, match="contact_gap"):
        gym.make("Ollie-v0", reference=path)


def test_wrong_action_shape_is_a_clear_error():
    env = gym.make("Ollie-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(5,\)"):
        env.step(np.zeros(4))


def test_bad_keyword_values_are_clear_errors():
    with pytest.raises(ValueError, match="action_mode"):
        gym.make("Ollie-v0", action_mode="torque")
    with pytest.raises(KeyError, match="reward_weights key 'style'"):
        gym.make("Ollie-v0", reward_weights={"style": 1.0})
    with pytest.raises(ValueError, match="obs_noise"):
        gym.make("Ollie-v0", obs_noise=-1.0)
    with pytest.raises(ValueError, match="landing_bonus"):
        gym.make("Ollie-v0", landing_bonus=float("nan"))
    with pytest.raises(KeyError, match="nope"):
        gym.make("Ollie-v0", params={"nope": 1.0})
    with pytest.raises(ValueError, match="pd_range"):
        gym.make("Ollie-v0", pd_range="wide")
    with pytest.raises(ValueError, match="pd_range keys"):
        gym.make("Ollie-v0", pd_range={"knee": 1.0})
    with pytest.raises(ValueError, match="positive"):
        gym.make("Ollie-v0", pd_range={"leg": 0.0})


def test_record_video_wrapper_writes_an_mp4(tmp_path):
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(
        gym.make("Ollie-v0", render_mode="rgb_array", reference_state_init=False),
        str(tmp_path / "videos"),
        episode_trigger=lambda episode: True,
        disable_logger=True,
    )
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.zeros(5))
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


@pytest.mark.parametrize("manoeuvre", ("SO", "OD"))
def test_landing_bonus_is_paid_once_at_the_end_for_a_landed_rider(manoeuvre):
    """Same seed, same actions: the rewards differ only at the last step, by
    the bonus, and only when the rider ended landed, on the board, upright."""
    kwargs = dict(manoeuvre=manoeuvre, reference_state_init=False, init_noise=0.3)
    plain, bonus = gym.make("Ollie-v0", **kwargs), gym.make("Ollie-v0", landing_bonus=5.0, **kwargs)
    paid = []
    for seed in range(3):
        plain.reset(seed=seed)
        bonus.reset(seed=seed)
        zero = np.zeros(5, dtype=np.float32)
        while True:
            _, r0, term, trunc, info = plain.step(zero)
            _, r1, term1, trunc1, _ = bonus.step(zero)
            assert (term, trunc) == (term1, trunc1)
            if term or trunc:
                break
            assert r1 == r0
        parts = info["ollie"]
        earned = trunc and parts["landed"] and parts["on_board"] and parts["upright"]
        assert r1 - r0 == pytest.approx(5.0 if earned else 0.0)
        paid.append(earned)
    assert len(paid) == 3
