"""The mixture student: it keeps two routes apart where one Gaussian averages them."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from agents import imitate
from agents.mixture import MixtureGaussianDistribution


@pytest.fixture(scope="module")
def env():
    return imitate.make_env(6)


def _two_routes(env, n: int = 64) -> imitate.Dataset:
    """Each observation labelled twice: every joint +0.8 and every joint -0.8."""
    obs = np.array([env.reset(seed=s)[0] for s in range(n)], dtype=np.float32)
    up = np.full((n, 6), 0.8, dtype=np.float32)
    return imitate.Dataset(np.concatenate([obs, obs]), np.concatenate([up, -up]))


def test_the_mode_is_the_mean_of_the_heaviest_component() -> None:
    dist = MixtureGaussianDistribution(action_dim=2, n_components=3)
    logits = torch.tensor([[0.0, 2.0, -1.0], [3.0, 0.0, 0.0]])
    means = torch.tensor([[1.0, 1.0, 2.0, 2.0, 3.0, 3.0], [-1.0, -2.0, 0.0, 0.0, 5.0, 5.0]])
    log_std = torch.zeros(2, 6)
    dist.proba_distribution(torch.cat([logits, means, log_std], dim=1))
    np.testing.assert_allclose(dist.mode().numpy(), [[2.0, 2.0], [-1.0, -2.0]])
    assert dist.sample().shape == (2, 2) and dist.log_prob(torch.zeros(2, 2)).shape == (2,)


def test_a_mixture_keeps_one_of_two_routes_where_a_gaussian_averages_them(env) -> None:
    data = _two_routes(env)
    gaussian = imitate.make_student(env, seed=0)
    mixture = imitate.make_student(env, seed=0, student="mixture", n_components=3)
    imitate.behaviour_clone(gaussian, data, epochs=60, loss="nll")
    imitate.behaviour_clone(mixture, data, epochs=60, loss="nll")
    g, _ = gaussian.predict(data.obs[:64], deterministic=True)
    m, _ = mixture.predict(data.obs[:64], deterministic=True)
    assert np.abs(g).mean() < 0.3  # between the routes
    assert np.abs(np.abs(m) - 0.8).mean() < 0.15  # on one of them
    # One route for the whole action, not a mix of the routes' entries.
    assert np.all(np.abs(np.sign(m).sum(axis=1)) == 6)


def test_a_mixture_student_saves_loads_and_finetunes_as_a_ppo_zip(env, tmp_path) -> None:
    from stable_baselines3 import PPO

    from agents.mixture import MixturePolicy

    student = imitate.make_student(env, seed=0, student="mixture", n_components=2)
    tuned = imitate.finetune(student, 6, steps=512, warmup=0, out=tmp_path, eval_freq=10**6, eval_episodes=1)
    assert isinstance(tuned.policy, MixturePolicy) and tuned.num_timesteps >= 512
    tuned.save(tmp_path / "mixture.zip")
    loaded = PPO.load(tmp_path / "mixture.zip", device="cpu")
    assert isinstance(loaded.policy, MixturePolicy) and loaded.policy.n_components == 2
    obs = np.array([env.reset(seed=s)[0] for s in range(4)])
    np.testing.assert_array_equal(tuned.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0])


def test_bad_student_settings_are_refused(env, tmp_path) -> None:
    with pytest.raises(ValueError, match="student"):
        imitate.make_student(env, seed=0, student="flow")
    with pytest.raises(ValueError, match="n_components"):
        imitate.make_student(env, seed=0, student="mixture", n_components=0)
    with pytest.raises(ValueError, match="mse"):
        imitate.behaviour_clone(imitate.make_student(env, seed=0, student="mixture"), _two_routes(env, 2), 1, "mse")
    with pytest.raises(SystemExit):
        imitate.main(["--student", "mixture", "--loss", "mse", "--out", str(tmp_path)])
    with pytest.raises(SystemExit):
        imitate.main(["--env-kwargs", "w_colision:100", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="w_colision"):
        imitate.check_env_kwargs({"w_colision": 100.0})
    assert imitate.check_env_kwargs({"w_collision": 100.0}) == {"w_collision": 100.0}
    with pytest.raises(ValueError, match="w_colision"):
        imitate.finetune(imitate.make_student(env, seed=0), 6, 8, 0, tmp_path, env_kwargs={"w_colision": 1.0})
