"""Learning from the ELM expert: behaviour cloning, then DAgger, into an ordinary SB3 policy.

    python -m agents.imitate [--episodes 100] [--rounds 2] [--label fresh|follow] [--loss nll|mse]
                             [--student gaussian|mixture] [--finetune STEPS] [--out agents/trained/bc-dagger]

1. Demonstrations: ``--episodes`` expert episodes on ``random`` scenes (seeds from
   :data:`TRAIN_SEED`), every (observation, action) pair kept.
2. Behaviour cloning into the actor of an SB3 PPO policy: ``--student gaussian`` is SB3's
   ``MlpPolicy`` (one Gaussian), ``mixture`` a :class:`~agents.mixture.MixturePolicy` of
   ``--components`` Gaussians that can keep several routes. ``mse`` regresses the
   Gaussian's mean on the expert's action, ``nll`` maximises the likelihood of the
   expert's action under the student's distribution.
3. ``--rounds`` of DAgger: the student drives (each step the expert's action instead with
   probability ``beta ** round``), the expert labels every state the student visited, the
   student is trained again on all labels so far. ``--label fresh`` labels a state with the
   first step of a plan made from that state alone (a function of the observation);
   ``follow`` runs the expert alongside the episode with its memory (it follows its plan
   and replans when the arm strays), as it acts when it drives. ``--dagger-minutes``
   starts no round after that much wall clock. ``--mirror`` adds the mirror image about
   the x-axis of every label, demonstrations and DAgger alike (the arm is symmetric).

4. With ``--finetune STEPS``, PPO fine-tuning of the student on 8 training envs (seeds
   apart from the evaluation ones): the critic alone learns for ``--warmup`` steps (the
   actor frozen, so that an untrained value function cannot undo the cloning), then both;
   ``evaluations.npz`` records success every ``--eval-freq`` steps, the best evaluated
   model is kept (``best_model.zip``, and it is the result), and the run stops at
   ``--max-minutes`` of wall clock if the steps are not done by then.

The result is a PPO zip (``PPO.load`` opens it; ``python -m baselines.evaluate --model
ppo:OUT`` scores it), with ``report.json`` (success and contact rate after each stage on
evaluation seeds never used here, expert episodes and labels used) and ``command.txt``.
Loading a zip unpickles it, which can run code: load only files you trust.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import hrm_gym  # noqa: F401  (registers the environments)
from agents.cli import LiteralDict
from baselines.evaluate import ARMS
from baselines.results import check_out_folder
from hrm_gym import checks
from hrm_gym.layout import ObservationLayout

__all__ = [
    "Dataset",
    "expert_steps",
    "collect_demonstrations",
    "behaviour_clone",
    "dagger_round",
    "evaluate",
    "finetune",
    "main",
]

#: First seed of the training scenes; evaluation uses :data:`EVAL_SEED` and on.
TRAIN_SEED = 10_000
EVAL_SEED = 100_000
#: First seed of the scenes on which fine-tuning picks its best model (apart from both).
VALIDATION_SEED = 50_000


@dataclass
class Dataset:
    """Observations, the expert's actions for them and each pair's weight in the loss (``None``: all 1)."""

    obs: np.ndarray
    actions: np.ndarray
    weights: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.obs.shape[0])

    def weight_array(self) -> np.ndarray:
        """Each pair's weight ``(N,)``."""
        return np.ones(len(self), dtype=np.float32) if self.weights is None else self.weights

    def extend(self, obs: np.ndarray, actions: np.ndarray, weights: np.ndarray | None = None) -> Dataset:
        """A dataset with these pairs (and their weights, default 1) added."""
        both = None
        if self.weights is not None or weights is not None:
            new = np.ones(len(obs), dtype=np.float32) if weights is None else weights
            both = np.concatenate([self.weight_array(), new]).astype(np.float32)
        return Dataset(np.concatenate([self.obs, obs]), np.concatenate([self.actions, actions]), both)

    def with_mirror(self, layout: ObservationLayout) -> Dataset:
        """This dataset and its mirror image about the x-axis (mirrored observations, negated actions).

        The arm and its physics are symmetric about the x-axis, so an expert label stays
        a correct label of the mirrored state: twice the labels from the same episodes.
        """
        return self.extend(layout.mirror(self.obs), -self.actions, self.weights)


def make_env(n_links: int, shield: bool = False, env_kwargs: dict[str, Any] | None = None) -> gym.Env:
    """The training and evaluation env: the suite's arm, ``random`` scenes; behind the safety shield if asked.

    ``env_kwargs`` are further ``HRMAvoid-v0`` parameters (not the arm's), checked by
    :func:`check_env_kwargs`.
    """
    from baselines.shield import ShieldWrapper

    env = gym.make("HRMAvoid-v0", **ARMS[n_links], **check_env_kwargs(env_kwargs or {}))
    return ShieldWrapper(env) if shield else env


#: One env step: observation, action, reward, next observation, terminated, truncated, info.
Step = tuple[np.ndarray, np.ndarray, float, np.ndarray, bool, bool, dict[str, Any]]


def expert_steps(
    env: gym.Env, episodes: int, seed: int = TRAIN_SEED, expert: dict[str, Any] | None = None
) -> Iterator[Step]:
    """Every step of ``episodes`` expert episodes, on the scenes of seeds ``seed``, ``seed + 1``, ...

    ``expert``: keyword arguments of :class:`~baselines.expert.ELMExpert` (its ``margin``,
    ``finish_radius``, ...), none for its defaults.
    """
    from baselines.expert import ELMExpert

    policy = ELMExpert(env, **(expert or {}))
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        start, done = True, False
        while not done:
            action, _ = policy.predict(obs, episode_start=np.array([start]))
            next_obs, reward, terminated, truncated, info = env.step(action)
            yield obs, action, float(reward), next_obs, terminated, truncated, info
            obs, start, done = next_obs, False, terminated or truncated


def collect_demonstrations(
    env: gym.Env, episodes: int, seed: int = TRAIN_SEED, expert: dict[str, Any] | None = None
) -> Dataset:
    """Every (observation, action) of ``episodes`` expert episodes (``expert`` as :func:`expert_steps`)."""
    steps = [(obs, action) for obs, action, *_ in expert_steps(env, episodes, seed, expert)]
    obs_list, act_list = zip(*steps) if steps else ((), ())
    return Dataset(np.array(obs_list, dtype=np.float32), np.array(act_list, dtype=np.float32))


#: How :func:`finetune` picks its best model.
SELECTIONS = ("reward", "success")

#: Whether :func:`finetune`'s validation episodes act through the shield or without it.
VALIDATIONS = ("shield", "bare")

#: The students :func:`make_student` builds.
STUDENTS = ("gaussian", "mixture")


def make_student(
    env: gym.Env, seed: int, student: str = "gaussian", n_components: int = 5, net_arch: Sequence[int] = (256, 256)
) -> Any:
    """An untrained SB3 PPO model whose policy is the student.

    ``gaussian``: SB3's ``MlpPolicy`` (one Gaussian); ``mixture``:
    :class:`~agents.mixture.MixturePolicy` with ``n_components`` Gaussians, which can keep
    several routes apart. ``net_arch``: the hidden layer widths of actor and critic.
    """
    import torch
    from stable_baselines3 import PPO

    from agents.mixture import MixturePolicy

    if student not in STUDENTS:
        raise ValueError(f"student must be one of {STUDENTS}, got {student!r}")
    if not net_arch or any(int(w) < 1 for w in net_arch):
        raise ValueError(f"net_arch must be one or more layer widths >= 1, got {list(net_arch)}")
    torch.set_num_threads(1)
    kwargs: dict[str, Any] = {"net_arch": [int(w) for w in net_arch]}
    if student == "mixture":
        kwargs["n_components"] = n_components
    policy = MixturePolicy if student == "mixture" else "MlpPolicy"
    return PPO(policy, env, policy_kwargs=kwargs, seed=seed, device="cpu", verbose=0)


def load_student(path: Path) -> Any:
    """A saved PPO student (``--init``); it must be a file you trust, as loading unpickles it."""
    from stable_baselines3 import PPO

    if not Path(path).is_file():
        raise ValueError(f"init must be an existing PPO zip, got {str(path)!r}")
    return PPO.load(path, device="cpu")


def action_error(model: Any, data: Dataset) -> float:
    """Mean squared error of the student's deterministic actions against the labels."""
    actions, _ = model.predict(data.obs, deterministic=True)
    return float(np.mean((actions - data.actions) ** 2))


def behaviour_clone(model: Any, data: Dataset, epochs: int = 30, loss: str = "nll", seed: int = 0) -> list[float]:
    """Train the student's policy on the dataset (Adam, batches of 256); the loss per epoch."""
    import torch
    from stable_baselines3.common.distributions import DiagGaussianDistribution

    policy = model.policy
    policy.set_training_mode(True)
    optimiser = torch.optim.Adam(policy.parameters(), lr=1e-3)
    obs = torch.as_tensor(data.obs)
    target = torch.as_tensor(np.clip(data.actions, -1.0, 1.0))
    weights = None if data.weights is None else torch.as_tensor(data.weights)
    rng = np.random.default_rng(seed)
    losses = []
    for _ in range(epochs):
        order = rng.permutation(len(data))
        total = 0.0
        for start in range(0, len(order), 256):
            idx = torch.as_tensor(order[start : start + 256])
            dist = policy.get_distribution(obs[idx])
            if loss == "mse":
                if not isinstance(dist, DiagGaussianDistribution):
                    raise ValueError("loss 'mse' needs a Gaussian student; use loss 'nll' for a mixture")
                each = ((dist.distribution.mean - target[idx]) ** 2).mean(dim=1)
            else:
                each = -dist.log_prob(target[idx])
            value = each.mean() if weights is None else (weights[idx] * each).sum() / weights[idx].sum()
            optimiser.zero_grad()
            value.backward()
            optimiser.step()
            total += float(value.detach()) * len(idx)
        losses.append(total / len(data))
    policy.set_training_mode(False)
    return losses


def dagger_round(
    model: Any,
    env: gym.Env,
    episodes: int,
    beta: float,
    label: str,
    seed: int,
    rng: np.random.Generator,
    expert: dict[str, Any] | None = None,
    intervention_weight: float = 0.0,
    shield_labels: bool = False,
    scenes: list[int] | None = None,
    failed: set[int] | None = None,
    arms: int = 1,
    disagreement_weight: float = 0.0,
) -> tuple[Dataset, int]:
    """Student-driven episodes labelled by the expert; the new pairs and how many labels were made.

    ``expert``: keyword arguments of :class:`~baselines.expert.ELMExpert`, none for its defaults.
    ``intervention_weight``: where the student acts and the safety shield would change its
    action, the label weighs ``1 + intervention_weight`` in the loss (0: every label weighs 1).
    ``shield_labels``: there the label is the shield's action instead of the expert's (the
    student's own way past the circle, kept clear), so that the bare student learns to stop
    where the shield would have stopped it.
    ``disagreement_weight``: where the student acts against the expert's label (their dot
    product below 0: the expert would turn back), the label weighs that much more.
    ``scenes``: the reset seeds of the episodes (``seed .. seed + episodes - 1`` if none);
    ``failed``: where given, the seeds of the episodes that did not end in success are added to
    it and those that did are taken out.
    ``arms``: episodes run at once, as the arms of one native vector env of ``env``'s settings
    (:class:`hrm_gym.vector.HRMAvoidVectorEnv`; not behind the shield wrapper), the student's
    actions for all of them in one forward pass; each episode and its labels are what they would
    be alone, and the pairs come in the order of the scenes. The expert's share ``beta`` is
    drawn per arm and step, so the draws fall otherwise than one episode after another.
    """
    from baselines.expert import ELMExpert
    from baselines.shield import SafetyShield

    scenes = list(scenes if scenes is not None else range(seed, seed + episodes))
    rule = _LabelRule(intervention_weight, shield_labels, disagreement_weight)
    if arms > 1 and len(scenes) > 1 and not _behind_shield(env):
        return _dagger_round_arms(
            model, env, scenes, min(arms, len(scenes)), beta, label, rng, expert or {}, rule, failed
        )
    labeller = ELMExpert(env, **(expert or {}))
    shield = SafetyShield(env) if rule.uses_shield else None
    obs_list, act_list, weights = [], [], []
    for scene in scenes:
        obs, _ = env.reset(seed=scene)
        start, done = True, False
        info: dict[str, Any] = {}
        while not done:
            fresh = label == "fresh"
            expert_action, _ = labeller.predict(obs, episode_start=np.array([start or fresh]))
            obs_list.append(obs)
            taught, weight = expert_action, 1.0
            if rng.random() < beta:
                action = expert_action
            else:
                action, _ = model.predict(obs, deterministic=True)
                taught, weight = _student_label(expert_action, action, obs, shield, rule)
            act_list.append(taught)
            weights.append(weight)
            obs, _, terminated, truncated, info = env.step(action)
            start, done = False, terminated or truncated
        if failed is not None:
            (failed.discard if info.get("is_success") and not info.get("collision") else failed.add)(scene)
    return _round_data(obs_list, act_list, weights, rule)


def _round_data(obs: list[Any], actions: list[Any], weights: list[float], rule: _LabelRule) -> tuple[Dataset, int]:
    """A DAgger round's pairs as a :class:`Dataset` (weighed where ``rule`` weighs), and their count."""
    data = Dataset(
        np.array(obs, dtype=np.float32),
        np.array(actions, dtype=np.float32),
        np.array(weights, dtype=np.float32) if rule.weighs else None,
    )
    return data, len(data)


@dataclass(frozen=True)
class _LabelRule:
    """How a DAgger label of a state where the student acted is made and weighed (see :func:`dagger_round`)."""

    intervention_weight: float = 0.0
    shield_labels: bool = False
    disagreement_weight: float = 0.0

    @property
    def uses_shield(self) -> bool:
        return self.intervention_weight > 0.0 or self.shield_labels

    @property
    def weighs(self) -> bool:
        return self.intervention_weight > 0.0 or self.disagreement_weight > 0.0


def _student_label(
    expert_action: np.ndarray, action: np.ndarray, obs: np.ndarray, shield: Any, rule: _LabelRule
) -> tuple[np.ndarray, float]:
    """The label of a state where the student took ``action``, and its weight in the cloning loss."""
    taught, weight = expert_action, 1.0
    if shield is not None:
        safe, changed = shield.filter(obs, action)
        if changed:
            weight += rule.intervention_weight
            taught = safe if rule.shield_labels else taught
    if rule.disagreement_weight > 0.0 and float(np.dot(action, expert_action)) < 0.0:
        weight += rule.disagreement_weight
    return taught, weight


def _dagger_round_arms(
    model: Any,
    env: gym.Env,
    scenes: list[int],
    arms: int,
    beta: float,
    label: str,
    rng: np.random.Generator,
    expert: dict[str, Any],
    rule: _LabelRule,
    failed: set[int] | None,
) -> tuple[Dataset, int]:
    """:func:`dagger_round` with ``arms`` episodes at once, in one native vector env."""
    from baselines.expert import ELMExpert
    from baselines.shield import SafetyShield

    assert env.spec is not None  # made by gym.make
    kwargs: dict[str, Any] = dict(env.spec.kwargs)
    if env.spec.max_episode_steps is not None:
        kwargs["max_episode_steps"] = env.spec.max_episode_steps
    venv: Any = gym.make_vec(env.spec.id, num_envs=arms, vectorization_mode="vector_entry_point", **kwargs)
    labellers = [ELMExpert(env, **expert) for _ in range(arms)]
    shield = SafetyShield(env) if rule.uses_shield else None
    pairs: list[tuple[list[np.ndarray], list[np.ndarray], list[float]]] = [([], [], []) for _ in scenes]
    playing: list[int | None] = list(range(arms))  # each arm's episode (an index of scenes), None once none is left
    waiting = iter(range(arms, len(scenes)))
    obs, _ = venv.reset(seed=scenes[:arms])
    starts = np.ones(arms, dtype=bool)
    fresh = label == "fresh"
    while any(scene is not None for scene in playing):
        live = [i for i, scene in enumerate(playing) if scene is not None]
        student, _ = model.predict(obs[live], deterministic=True)
        actions = np.zeros((arms, student.shape[1]), dtype=np.float32)
        for j, i in enumerate(live):
            taught, _ = labellers[i].predict(obs[i], episode_start=np.array([starts[i] or fresh]))
            scene_obs, scene_actions, scene_weights = pairs[playing[i]]  # type: ignore[index]
            scene_obs.append(obs[i])
            action, weight = taught, 1.0
            if rng.random() >= beta:
                action = student[j]
                taught, weight = _student_label(taught, action, obs[i], shield, rule)
            scene_actions.append(taught)
            scene_weights.append(weight)
            actions[i] = action
        obs, _, terminated, truncated, info = venv.step(actions)
        starts[:] = False
        ended = (terminated | truncated) & np.array([scene is not None for scene in playing])
        if not ended.any():
            continue
        seeds: list[int | None] = [None] * arms
        for i in np.flatnonzero(ended).tolist():
            if failed is not None:
                won = info["is_success"][i] and not info["collision"][i]
                (failed.discard if won else failed.add)(scenes[playing[i]])  # type: ignore[index]
            playing[i] = episode = next(waiting, None)
            seeds[i] = None if episode is None else scenes[episode]
        again = np.array([seed is not None for seed in seeds])
        if again.any():
            obs, _ = venv.reset(seed=seeds, options={"reset_mask": again})
            starts |= again
    venv.close()
    obs_list = [o for episode in pairs for o in episode[0]]
    act_list = [a for episode in pairs for a in episode[1]]
    weights = [w for episode in pairs for w in episode[2]]
    return _round_data(obs_list, act_list, weights, rule)


def _behind_shield(env: gym.Env) -> bool:
    """Whether ``env`` acts through the safety shield wrapper."""
    from baselines.shield import ShieldWrapper

    while isinstance(env, gym.Wrapper):
        if isinstance(env, ShieldWrapper):
            return True
        env = env.env
    return False


def revisited_scenes(failed: set[int], share: float, episodes: int, seed: int, rng: np.random.Generator) -> list[int]:
    """The reset seeds of a DAgger round: up to ``share`` of its episodes on scenes the student failed, the rest new.

    The revisits are drawn from ``failed`` without repeats (in sorted order first, so that a
    run is reproducible); the new scenes are ``seed``, ``seed + 1``, ... as without revisits.
    """
    pool = sorted(failed)
    count = min(len(pool), int(share * episodes))
    again = [pool[i] for i in rng.choice(len(pool), size=count, replace=False)] if count else []
    return again + list(range(seed, seed + episodes - count))


def evaluate(model: Any, env: gym.Env, episodes: int, seed: int = EVAL_SEED) -> dict[str, float]:
    """Success and contact rates of the student's deterministic policy on the evaluation seeds."""
    success = contact = 0
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        done = touched = False
        info: dict[str, Any] = {}
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            touched |= bool(info["collision"])
            done = terminated or truncated
        success += bool(info["is_success"]) and not touched
        contact += touched
    return {"success": success / episodes, "contact": contact / episodes}


def _actor_parameters(policy: Any) -> list[Any]:
    """The parameters of an SB3 actor-critic policy that only the actor uses."""
    shared = getattr(policy, "share_features_extractor", True)
    parts = [policy.mlp_extractor.policy_net, policy.action_net]
    params = [p for part in parts for p in part.parameters()]
    if hasattr(policy, "log_std"):
        params.append(policy.log_std)
    if not shared:
        params += list(policy.pi_features_extractor.parameters())
    return params


def check_env_kwargs(env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """``env_kwargs`` if every key is a parameter of ``HRMAvoid-v0`` other than the arm's; else ``ValueError``."""
    import inspect

    from hrm_gym.env import HRMAvoidEnv

    allowed = set(inspect.signature(HRMAvoidEnv.__init__).parameters) - {"self", "joint_limit", "render_mode", *ARMS[6]}
    return checks.mapping("env_kwargs", env_kwargs, allowed)


def finetune(
    model: Any,
    n_links: int,
    steps: int,
    warmup: int,
    out: Path,
    eval_freq: int = 50_000,
    eval_episodes: int = 50,
    max_minutes: float = 60.0,
    seed: int = 0,
    learning_rate: float = 3e-5,
    env_kwargs: dict[str, Any] | None = None,
    shield: bool = False,
    w_intervention: float = 0.0,
    select: str = "reward",
    action_std: float | None = None,
    validate: str | None = None,
) -> Any:
    """PPO from the student's policy: the critic alone for ``warmup`` steps, then actor and critic.

    Hyperparameters are those of the shipped ``ppo.yml`` (8 envs, 256 steps each, batches of
    256) on raw observations, as the student was cloned on them, with a lower learning rate
    and a KL target of 0.02, so that the first updates do not undo the cloning.
    Evaluations (``eval_episodes`` on seeds from :data:`VALIDATION_SEED`, so that picking
    the best does not see the evaluation seeds) go to ``out/evaluations.npz``, the best
    evaluated model to ``out/best_model.zip``. ``env_kwargs`` (for example a heavier
    ``w_collision``) change the training and validation envs, not the arm. With ``shield``
    both envs act through :class:`~baselines.shield.ShieldWrapper` (the training env charging
    ``w_intervention`` per unit of change). ``select``: the best model is the one of the
    highest mean return (``reward``) or success rate (``success``, return breaking ties).
    ``action_std`` (a Gaussian student only) sets the exploration noise to this standard
    deviation in action units and holds it there, so that the policy PPO trains is close to
    the deterministic one that is evaluated; ``None`` keeps the student's own, learned.
    ``validate``: whether the validation episodes act through the shield (``"shield"``) or
    without it (``"bare"``); ``None`` follows ``shield``. Training behind the shield with a
    cost on its changes and validating bare picks the model that needs the shield least.
    Returns the model as training left it.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList, EvalCallback

    from agents.callbacks import StopAfterMinutes, SuccessEvalCallback

    if select not in SELECTIONS:
        raise ValueError(f"select must be one of {SELECTIONS}, got {select!r}")
    if validate is not None and validate not in VALIDATIONS:
        raise ValueError(f"validate must be one of {VALIDATIONS} or None, got {validate!r}")
    torch.set_num_threads(1)
    kwargs = {**ARMS[n_links], **check_env_kwargs(env_kwargs or {})}
    train_env = _training_envs(kwargs, shield, w_intervention)
    eval_env = _validation_env(kwargs, shield if validate is None else validate == "shield")
    for stale in ("best_model.zip", "evaluations.npz"):
        (out / stale).unlink(missing_ok=True)
    tuned = PPO(
        model.policy_class, train_env, n_steps=256, batch_size=256, n_epochs=10, learning_rate=learning_rate,
        target_kl=0.02, policy_kwargs=model.policy_kwargs, seed=seed, device="cpu", verbose=0,
    )  # fmt: skip
    tuned.policy.load_state_dict(model.policy.state_dict())
    if action_std is not None:
        _hold_action_std(tuned.policy, action_std)
    evaluations = (SuccessEvalCallback if select == "success" else EvalCallback)(
        eval_env, eval_freq=max(1, eval_freq // 8), n_eval_episodes=eval_episodes, log_path=str(out),
        best_model_save_path=str(out), verbose=0,
    )  # fmt: skip
    deadline = StopAfterMinutes(max_minutes)
    callbacks = CallbackList([evaluations, deadline])
    actor = [p for p in _actor_parameters(tuned.policy) if p.requires_grad]  # not a held std
    for p in actor:
        p.requires_grad_(False)
    tuned.learn(min(warmup, steps), callback=callbacks, reset_num_timesteps=True)
    for p in actor:
        p.requires_grad_(True)
    if steps > warmup and deadline.continue_training:
        tuned.learn(steps - warmup, callback=callbacks, reset_num_timesteps=False)
    train_env.close()
    eval_env.close()
    return tuned


def _training_envs(env_kwargs: dict[str, Any], shield: bool, w_intervention: float) -> Any:
    """PPO's 8 training envs, with episode statistics: one native vector env, or single envs behind the shield."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.vecenv import ArmsVecEnv
    from baselines.shield import ShieldWrapper

    keywords = ("is_success", "contacts")
    if not shield:
        return VecMonitor(ArmsVecEnv("HRMAvoid-v0", 8, seed=TRAIN_SEED, env_kwargs=env_kwargs), info_keywords=keywords)
    return make_vec_env(
        "HRMAvoid-v0", n_envs=8, seed=TRAIN_SEED, env_kwargs=env_kwargs, monitor_kwargs={"info_keywords": keywords},
        wrapper_class=ShieldWrapper, wrapper_kwargs={"w_intervention": w_intervention},
    )  # fmt: skip


def _validation_env(env_kwargs: dict[str, Any], shield: bool) -> Any:
    """The fine-tuning's validation env: one env on the validation seeds, behind the shield if asked."""
    from stable_baselines3.common.env_util import make_vec_env

    from baselines.shield import ShieldWrapper

    wrap: dict[str, Any] = {"wrapper_class": ShieldWrapper} if shield else {}
    return make_vec_env("HRMAvoid-v0", n_envs=1, seed=VALIDATION_SEED, env_kwargs=env_kwargs, **wrap)


def _hold_action_std(policy: Any, std: float) -> None:
    """Set a Gaussian policy's state-independent standard deviation to ``std`` and stop it learning."""
    import math

    std = checks.number("action_std", std, low=0.0, high=1.0, low_open=True)
    log_std = getattr(policy, "log_std", None)
    if log_std is None:
        raise ValueError("action_std needs a Gaussian student (SB3's MlpPolicy), not a mixture")
    log_std.data.fill_(math.log(std))
    log_std.requires_grad_(False)


@dataclass
class Stage:
    """One line of the report."""

    stage: str
    demonstrations: int  #: expert-driven episodes
    dagger_episodes: int  #: student-driven episodes the expert labelled
    labels: int
    success: float
    contact: float
    action_mse: float
    seconds: float


def main(argv: list[str] | None = None) -> list[Stage]:
    """Demonstrations, BC, DAgger rounds; save the student and the report."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=100, help="expert demonstration episodes")
    parser.add_argument("--rounds", type=int, default=2, help="DAgger rounds")
    parser.add_argument("--round-episodes", type=int, default=50, help="student episodes per DAgger round")
    parser.add_argument(
        "--dagger-minutes", type=float, default=None, help="start no DAgger round after this many minutes of the run"
    )
    parser.add_argument(
        "--mirror", action="store_true", help="add every label's mirror image about the x-axis (twice the labels)"
    )
    parser.add_argument("--beta", type=float, default=0.5, help="expert share of control in round 1 (beta**round)")
    parser.add_argument("--label", choices=["fresh", "follow"], default="fresh")
    parser.add_argument(
        "--expert-margin", type=float, default=0.02,
        help="clearance the expert's plans keep from the circles [m] (baselines.expert.ELMExpert's margin)",
    )  # fmt: skip
    parser.add_argument(
        "--finish-radius", type=float, default=0.0,
        help="the expert's labels within this distance of the target [m] head straight for the nearest posture "
        "reaching it where that is free (baselines.expert.ELMExpert's finish_radius); 0: the plan's labels",
    )  # fmt: skip
    parser.add_argument(
        "--joint-search", action="store_true",
        help="the expert searches joint space where every end-effector route fails (ELMExpert's joint_search; "
        "off: the labels of the shipped recipes)",
    )  # fmt: skip
    parser.add_argument(
        "--intervention-weight", type=float, default=0.0,
        help="a DAgger label where the safety shield would change the student's action weighs 1 + this in the loss",
    )  # fmt: skip
    parser.add_argument(
        "--arms", type=int, default=1,
        help="a DAgger round's episodes run this many at a time, as the arms of one native vector env, the student's "
        "actions in one forward pass (not with --shield)",
    )  # fmt: skip
    parser.add_argument(
        "--revisit", type=float, default=0.0,
        help="share of a DAgger round's episodes spent again on training scenes the student failed in earlier "
        "rounds (0: every round's scenes are new)",
    )  # fmt: skip
    parser.add_argument(
        "--disagreement-weight", type=float, default=0.0,
        help="a DAgger label against which the student acted (the expert would turn back) weighs 1 + this in the loss",
    )  # fmt: skip
    parser.add_argument(
        "--shield-labels", action="store_true",
        help="a DAgger label where the safety shield would change the student's action is the shield's action",
    )  # fmt: skip
    parser.add_argument("--loss", choices=["nll", "mse"], default="nll")
    parser.add_argument("--student", choices=STUDENTS, default="gaussian", help="the student's action distribution")
    parser.add_argument("--components", type=int, default=5, help="Gaussians of a mixture student")
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument(
        "--net-arch", type=int, nargs="+", default=[256, 256], help="hidden layer widths of a new student"
    )
    parser.add_argument("--eval-episodes", type=int, default=100)
    parser.add_argument("--n-links", type=int, default=6, choices=sorted(ARMS))
    parser.add_argument("--finetune", type=int, default=0, help="PPO fine-tuning steps after cloning (0: none)")
    parser.add_argument("--warmup", type=int, default=100_000, help="fine-tuning steps that train the critic alone")
    parser.add_argument("--eval-freq", type=int, default=100_000, help="fine-tuning steps between evaluations")
    parser.add_argument("--max-minutes", type=float, default=60.0, help="wall-clock bound of the fine-tuning")
    parser.add_argument("--finetune-lr", type=float, default=3e-5, help="learning rate of the fine-tuning")
    parser.add_argument(
        "--finetune-std", type=float, default=None,
        help="hold the fine-tuning's exploration noise at this std (action units, in (0, 1]); default: learned",
    )  # fmt: skip
    parser.add_argument(
        "--init", type=Path, default=None,
        help="start from this PPO zip instead of cloning (a trusted file: loading it runs code)",
    )  # fmt: skip
    parser.add_argument("--val-episodes", type=int, default=50, help="validation episodes per fine-tuning evaluation")
    parser.add_argument(
        "--select", choices=SELECTIONS, default="reward",
        help="the fine-tuned model kept: best validation return, or best success rate (return breaks ties)",
    )  # fmt: skip
    parser.add_argument(
        "--shield", action="store_true",
        help="act through the safety shield (baselines.shield) in DAgger, fine-tuning and every evaluation",
    )  # fmt: skip
    parser.add_argument(
        "--w-intervention", type=float, default=0.0,
        help="with --shield: fine-tuning reward taken off per unit of mean squared change the shield makes",
    )  # fmt: skip
    parser.add_argument(
        "--validate", choices=VALIDATIONS, default=None,
        help="the fine-tuning's validation episodes through the shield or bare (default: as --shield)",
    )  # fmt: skip
    parser.add_argument(
        "--env-kwargs", nargs="+", action=LiteralDict, default={},
        help="env parameters of every env of the run as key:value (rl_zoo3's syntax), e.g. observe_links:True",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("agents/trained/bc-dagger"))
    args = parser.parse_args(argv)
    _check_args(parser, args)
    initial = _check_run(parser, args)
    args.out.mkdir(parents=True, exist_ok=True)
    env = make_env(args.n_links, args.shield, args.env_kwargs)
    rng = np.random.default_rng(args.seed)
    t0 = time.perf_counter()
    expert = {"margin": args.expert_margin, "finish_radius": args.finish_radius, "joint_search": args.joint_search}
    data = collect_demonstrations(env, args.episodes, expert=expert)
    layout: ObservationLayout = env.get_wrapper_attr("layout")
    if args.mirror:
        data = data.with_mirror(layout)
    init_steps = 0
    if initial is not None:
        model = initial
        init_steps = int(model.num_timesteps)
        stages = [_stage("init", (0, 0, 0), model, env, data, args, t0)]
    else:
        model = make_student(env, args.seed, args.student, args.components, args.net_arch)
        untrained = evaluate(model, env, args.eval_episodes)
        error = action_error(model, data)
        stages = [Stage("untrained", 0, 0, 0, untrained["success"], untrained["contact"], error, 0.0)]
        behaviour_clone(model, data, args.epochs, args.loss, args.seed)
        stages.append(_stage("bc", (args.episodes, 0, len(data)), model, env, data, args, t0))
    save = _Saver(args, argv, init_steps, t0)
    save(model, stages)
    seed = TRAIN_SEED + args.episodes
    dagger_episodes = 0
    failed: set[int] = set()
    for r in range(1, args.rounds + 1):
        if args.dagger_minutes is not None and time.perf_counter() - t0 > 60.0 * args.dagger_minutes:
            break
        scenes = revisited_scenes(failed, args.revisit, args.round_episodes, seed, rng)
        new, _ = dagger_round(
            model, env, args.round_episodes, args.beta**r, args.label, seed, rng, expert,
            args.intervention_weight, args.shield_labels, scenes, failed, args.arms, args.disagreement_weight,
        )  # fmt: skip
        if args.mirror:
            new = new.with_mirror(layout)
        seed += args.round_episodes
        dagger_episodes += args.round_episodes
        data = data.extend(new.obs, new.actions, new.weights)
        behaviour_clone(model, data, args.epochs, args.loss, args.seed + r)
        counts = (args.episodes, dagger_episodes, len(data))
        stages.append(_stage(f"dagger-{r}", counts, model, env, data, args, t0))
        save(model, stages)
    if args.finetune:
        model = finetune(
            model, args.n_links, args.finetune, args.warmup, args.out, args.eval_freq,
            min(args.val_episodes, args.eval_episodes), args.max_minutes, args.seed, args.finetune_lr, args.env_kwargs,
            args.shield, args.w_intervention, args.select, args.finetune_std, args.validate,
        )  # fmt: skip
        best = args.out / "best_model.zip"
        if best.is_file():  # written by this run's evaluations
            model = load_student(best)
        counts = (args.episodes, dagger_episodes, len(data))
        stages.append(_stage(f"ppo-{model.num_timesteps}", counts, model, env, data, args, t0))
        save(model, stages)
    print("| stage | expert episodes | DAgger episodes | labels | success | contact | action MSE | s |")
    print("|---|---|---|---|---|---|---|---|")
    for s in stages:
        print(
            f"| {s.stage} | {s.demonstrations} | {s.dagger_episodes} | {s.labels} | {s.success:.2f} | "
            f"{s.contact:.2f} | {s.action_mse:.3f} | {s.seconds:.0f} |"
        )
    return stages


def _check_args(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Exit with a usage error naming the flag when a setting is out of range."""
    for name in ("episodes", "epochs", "eval_episodes", "round_episodes", "val_episodes", "components", "arms"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1")
    if min(args.net_arch) < 1:
        parser.error("--net-arch widths must be >= 1")
    if args.arms > 1 and args.shield:
        parser.error("--arms steps bare arms; with --shield leave it at 1")
    if not 0.0 <= args.revisit <= 1.0:
        parser.error(f"--revisit must be a share in [0, 1], got {args.revisit}")
    if args.w_intervention < 0 or (args.w_intervention and not args.shield):
        parser.error("--w-intervention must be >= 0 and needs --shield")
    if args.validate == "shield" and not args.shield:
        parser.error("--validate shield needs --shield")
    if args.finetune_std is not None and not 0.0 < args.finetune_std <= 1.0:
        parser.error("--finetune-std must be in (0, 1]")
    if args.finetune_std is not None and args.student == "mixture":
        parser.error("--finetune-std needs --student gaussian")
    if args.student == "mixture" and args.loss == "mse":
        parser.error("--loss mse needs --student gaussian (a mixture is cloned by likelihood, --loss nll)")
    if args.dagger_minutes is not None and args.dagger_minutes <= 0:
        parser.error("--dagger-minutes must be > 0")
    if args.rounds < 0 or not 0.0 <= args.beta <= 1.0:
        parser.error("--rounds must be >= 0 and --beta in [0, 1]")
    if args.finetune < 0 or args.warmup < 0 or args.eval_freq < 1:
        parser.error("--finetune and --warmup must be >= 0 and --eval-freq >= 1")
    if args.finetune and args.warmup >= args.finetune:
        parser.error(f"--warmup {args.warmup} must be below --finetune {args.finetune}: the actor would never train")


def _check_run(parser: argparse.ArgumentParser, args: argparse.Namespace) -> Any:
    """The checks that read the env, the output folder and ``--init``; returns the ``--init`` model (or ``None``).

    ``--init`` is loaded here, before any demonstration is collected, and must be a PPO
    student of this run's arm and observation.
    """
    try:
        checks.number("--max-minutes", args.max_minutes, 0.0, low_open=True)
        checks.number("--finetune-lr", args.finetune_lr, 0.0, low_open=True)
        checks.number("--intervention-weight", args.intervention_weight, 0.0)
        checks.number("--disagreement-weight", args.disagreement_weight, 0.0)
        checks.number("--expert-margin", args.expert_margin, 0.0, low_open=True)
        checks.number("--finish-radius", args.finish_radius, 0.0)
        check_out_folder(args.out)
        check_env_kwargs(args.env_kwargs)
        make_env(args.n_links, args.shield, args.env_kwargs).close()
    except (TypeError, ValueError) as err:
        parser.error(str(err))
    if args.init is None:
        return None
    try:
        model = load_student(args.init)
    except Exception as err:  # a zip of another algorithm, a truncated file or no zip at all
        parser.error(f"--init {args.init}: cannot load it as a PPO student ({type(err).__name__}: {err})")
    env = make_env(args.n_links, False, args.env_kwargs)
    fits = model.observation_space == env.observation_space and model.action_space == env.action_space
    env.close()
    if not fits:
        parser.error(
            f"--init {args.init}: the model's spaces {model.observation_space.shape} -> {model.action_space.shape} "
            f"do not fit this run's env ({env.observation_space.shape} -> {env.action_space.shape}): "
            "another arm (--n-links) or observation blocks (--env-kwargs)"
        )
    return model


@dataclass
class _Saver:
    """Writes the student, ``report.json`` and ``command.txt`` after each stage (a stopped run keeps its last)."""

    args: Any
    argv: list[str] | None
    init_steps: int
    t0: float

    def __call__(self, model: Any, stages: list[Stage]) -> None:
        out = self.args.out
        model.save(out / f"{out.name}.zip")
        report = {
            "args": {k: str(v) for k, v in vars(self.args).items()},
            "init_steps": self.init_steps,  # PPO steps the --init model had trained before this run
            "stages": [asdict(s) for s in stages],
        }
        (out / "report.json").write_text(json.dumps(report, indent=2) + "\n")
        command = "python -m agents.imitate " + " ".join(sys.argv[1:] if self.argv is None else self.argv)
        (out / "command.txt").write_text(f"{command}\nwall time {time.perf_counter() - self.t0:.0f} s\n")


def _stage(
    name: str, counts: tuple[int, int, int], model: Any, env: gym.Env, data: Dataset, args: Any, t0: float
) -> Stage:
    """Evaluate the student after a stage: success and contact, action error on the labels so far."""
    res = evaluate(model, env, args.eval_episodes)
    error = action_error(model, data)
    return Stage(name, *counts, res["success"], res["contact"], error, time.perf_counter() - t0)


def cli() -> int:
    """Console-script entry point: :func:`main` on ``sys.argv``, exit status 0 once it has finished."""
    main()
    return 0


if __name__ == "__main__":
    raise SystemExit(cli())
