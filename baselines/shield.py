"""A safety shield: any policy's actions checked against the arm model, changed only where they would touch.

    shielded = ShieldedPolicy(model, env)           # an SB3 model, the expert, any predict()
    action, _ = shielded.predict(obs, deterministic=True)

    env = ShieldWrapper(gym.make("HRMAvoid-v0"))    # the same filter inside the env, for training

From the observation alone, the shield finds the posture an action commands (the servo
targets moved by the action in position control; the joints moved for one control period
at the commanded speeds, and at the mean of the observed and commanded ones, in velocity
control) and checks it, and the straight joint motion to it from the observed posture,
with :class:`~baselines.collision.CollisionChecker`. An action that passes is sent
unchanged. One that does not is replaced by the passing candidate nearest to it: the
action with its component towards the obstacle taken out (along the gradient of the
checker's :meth:`~baselines.collision.CollisionChecker.slack`), that action pushed away
from the obstacle, the action scaled down, or no motion. Where none passes (a start
closer than the margin), the candidate furthest inside the free set is sent.

The filter is a function of the observation, so a shielded policy stays Markov, and it
needs no expert: it knows the arm and the circles, not the way to the target. A policy
that pushes into an obstacle is held at the margin, so its episode times out instead of
touching. In position control (the default) this removes contact for the suite's 6-link
arm, and for its 12-link arm at ``margin=0.008``: the default margin there is half the link
width, the clearance at which the simulation stops starting the links at their commanded
velocities, and an arm held at it swings a few millimetres about its commands (one contact on
the suite). For longer arms, and in velocity control, the links lag their commands by more
than one step's check can bound, and the shield lowers contact without removing it
(``benchmarks/bench_shield.py``).
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from baselines.collision import CollisionChecker
from baselines.policy import EnvConstants, Observation, decode
from hrm_gym import checks
from hrm_gym.geometry import clearance
from hrm_gym.spec import ArmSpec
from hrm_gym.type_aliases import FloatArray, Joints, Obstacles

__all__ = ["SafetyShield", "ShieldWrapper", "ShieldedPolicy", "margin_bounds"]

#: Multiples of the unit push away from the obstacle that the candidates add.
_PUSHES = (0.25, 0.5, 1.0)
#: Scales of the policy's own action that the candidates try.
_SCALES = (0.5, 0.25)


def margin_bounds(spec: ArmSpec) -> tuple[float, float]:
    """The clearances [m] a shield's margin may take for ``spec``: a quarter link width to a tenth of the reach.

    A quarter link width is the least the collision checker allows.
    """
    return 0.25 * spec.link_width, 0.1 * spec.reach


class SafetyShield:
    """The filter: an action and an observation in, the action to send out.

    Args:
        env: The environment (or vector env) the actions are for; its arm and control
            constants are read once.
        margin: Clearance every commanded posture keeps to every circle [m], in
            ``[link_width / 4, reach / 10]`` (a quarter link width is the least the checker
            allows); ``None`` for 1 % of the reach (6 mm for the suite's arms) or that floor,
            whichever is larger, as the links follow their commands within a few
            millimetres. An arm closer than the margin is kept from coming closer.
        self_margin: Clearance between non-adjacent links [m]; ``None`` for 1 % of the
            reach or half a link width, whichever is larger.
    """

    def __init__(self, env: Any, margin: float | None = None, self_margin: float | None = None) -> None:
        self.c = EnvConstants.from_env(env)
        spec = self.c.spec
        floor, most = margin_bounds(spec)
        default = 0.01 * spec.reach
        if margin is None:
            self.margin = max(default, floor)
        else:
            self.margin = checks.number("margin", margin, floor, most)
        if self_margin is None:
            self.self_margin = max(default, 0.5 * spec.link_width)
        else:
            self.self_margin = checks.number("self_margin", self_margin, low=0.5 * spec.link_width)
        self._checkers: dict[bytes, CollisionChecker] = {}

    def checker_for(self, obstacles: Obstacles, margin: float) -> CollisionChecker:
        """The checker for a set of circles and a margin, built once per scene."""
        key = np.round(obstacles, 9).tobytes() + np.float64(margin).tobytes()
        if key not in self._checkers:
            if len(self._checkers) > 64:
                self._checkers.clear()
            self._checkers[key] = CollisionChecker(self.c.spec, obstacles, margin, self.self_margin)
        return self._checkers[key]

    def commanded(self, ob: Observation, actions: FloatArray) -> Joints:
        """The postures ``(C, n)`` that actions ``(C, n)`` command from the observed state."""
        lim = self.c.spec.joint_limit
        if self.c.control == "position" and ob.servo is not None:
            return np.clip(ob.servo + actions * self.c.max_delta, -lim, lim)
        return np.clip(ob.q + actions * (self.c.max_speed * self.c.period), -lim, lim)

    def reached(self, ob: Observation, actions: FloatArray) -> list[Joints]:
        """The postures ``(C, n)`` the arm may end the step in, one array per case checked.

        In position control, the commanded servo targets. In velocity control the links
        take part of the step to change speed, so also the posture reached at the mean of
        the observed and the commanded speeds.
        """
        ends = self.commanded(ob, actions)
        if self.c.control == "position" and ob.servo is not None:
            return [ends]
        mean = 0.5 * (ob.speeds / self.c.max_speed + actions)
        return [ends, self.commanded(ob, mean)]

    def passes(self, ob: Observation, actions: FloatArray, checker: CollisionChecker) -> np.ndarray:
        """Whether each action ``(C, n)`` ends the step in free postures over free motions."""
        ok = np.ones(len(actions), dtype=bool)
        starts = np.repeat(ob.q[None], len(actions), axis=0)
        for ends in self.reached(ob, actions):
            free, _ = checker.postures_free(ends)
            ok &= free & checker.motions_free(starts, ends)
        return ok

    def filter(self, observation: Any, action: Any) -> tuple[np.ndarray, bool]:
        """The action to send for one (unbatched) observation, and whether it differs from ``action``."""
        n = self.c.spec.n_links
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action must be a numeric array of shape ({n},)") from exc
        if a.size != n or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be {n} finite numbers, got shape {a.shape}")
        a = np.clip(a.reshape(n), -1.0, 1.0)
        ob = decode(observation, self.c)
        checker = self.checker_for(ob.obstacles, self._margin_at(ob))
        if self.passes(ob, a[None], checker)[0]:
            return a.astype(np.float32), False
        options = self.candidates(ob, a, checker)
        ok = self.passes(ob, options, checker)
        if ok.any():
            idx = np.flatnonzero(ok)
            best = idx[np.argmin(np.linalg.norm(options[idx] - a, axis=1))]
        else:
            slack = np.min([checker.slack(ends) for ends in self.reached(ob, options)], axis=0)
            best = int(np.argmax(slack))
        return options[best].astype(np.float32), True

    def candidates(self, ob: Observation, a: FloatArray, checker: CollisionChecker) -> FloatArray:
        """The replacement actions ``(C, n)`` tried for a blocked action ``a``."""
        n = a.size
        options = [a * s for s in _SCALES] + [np.zeros(n)]
        u = self._away(ob, a, checker)
        if u is not None:
            slide = a - min(0.0, float(a @ u)) * u
            options += [slide, u] + [slide + p * u for p in _PUSHES] + [a + p * u for p in _PUSHES]
        return np.clip(np.array(options), -1.0, 1.0)

    def _away(self, ob: Observation, a: FloatArray, checker: CollisionChecker) -> FloatArray | None:
        """The unit action that most raises the slack of ``a``'s commanded posture, or ``None`` where it is flat."""
        n = a.size
        step = 1e-3  # in action units: 5e-5 rad of command at the default max_delta
        probes = np.vstack([a[None], a[None] + step * np.eye(n)])
        slack = checker.slack(self.commanded(ob, probes))
        grad = (slack[1:] - slack[0]) / step
        norm = float(np.linalg.norm(grad))
        if not np.isfinite(norm) or norm < 1e-12:
            return None
        return grad / norm

    def _margin_at(self, ob: Observation) -> float:
        """The margin, or the observed clearance where the arm is closer, so that it comes no closer.

        Never below a quarter link width: closer than that, no action passes and the one
        furthest inside the free set is sent.
        """
        if ob.obstacles.shape[0] == 0:
            return self.margin
        c0 = float(clearance(ob.q, self.c.spec, ob.obstacles))
        return max(0.25 * self.c.spec.link_width, min(self.margin, c0))


class ShieldedPolicy:
    """A policy with SB3's ``predict`` protocol whose actions pass through a :class:`SafetyShield`.

    Args:
        policy: Anything with ``predict(obs, state, episode_start, deterministic)``.
        env: The environment the policy acts in.
        margin: As for :class:`SafetyShield`.
        self_margin: As for :class:`SafetyShield`.

    Attributes:
        decisions: Actions filtered so far.
        interventions: How many of them the shield changed.
    """

    def __init__(self, policy: Any, env: Any, margin: float | None = None, self_margin: float | None = None) -> None:
        self.policy = policy
        self.shield = SafetyShield(env, margin, self_margin)
        self.decisions = 0
        self.interventions = 0

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """The policy's actions for one observation ``(D,)`` or a batch ``(B, D)``, shielded."""
        actions, state = self.policy.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )
        first = observation["observation"] if isinstance(observation, dict) else observation
        if np.asarray(first).ndim == 1:
            safe, changed = self.shield.filter(observation, actions)
            self._count(changed)
            return safe, state
        n = self.shield.c.spec.n_links
        if np.shape(actions) != (len(first), n):
            raise ValueError(
                f"the shielded policy returned actions of shape {np.shape(actions)} for a batch of {len(first)} "
                f"observations; it must return one action per observation, ({len(first)}, {n})"
            )
        out = np.empty((len(first), n), dtype=np.float32)
        for i in range(len(first)):
            obs_i = {k: v[i] for k, v in observation.items()} if isinstance(observation, dict) else observation[i]
            out[i], changed = self.shield.filter(obs_i, np.asarray(actions)[i])
            self._count(changed)
        return out, state

    def _count(self, changed: bool) -> None:
        self.decisions += 1
        self.interventions += int(changed)

    @property
    def slots(self) -> Any:
        """The wrapped policy's per-env memory, so that clearing it here clears the policy's."""
        return self.policy.slots

    @slots.setter
    def slots(self, value: Any) -> None:
        self.policy.slots = value

    def __getattr__(self, name: str) -> Any:
        # The wrapped policy's planning_times, failures, ... for the evaluation's records.
        if name == "policy":
            raise AttributeError(name)
        return getattr(self.policy, name)


class ShieldWrapper(gym.Wrapper):
    """The shield inside the environment: each action is filtered before the env steps.

    For training under the shield (with rl_zoo3: ``env_wrapper: [baselines.shield.ShieldWrapper]``
    in the hyperparameters). ``info["shield"]`` is 1.0 on a step whose action the shield
    changed, else 0.0; ``info["shield_change"]`` the mean squared change.

    Args:
        env: An ``HRMAvoid`` environment.
        margin: As for :class:`SafetyShield`.
        w_intervention: Reward taken off per unit of mean squared change of the action, so
            that a policy learns not to lean on the shield (0: none). Added to the step's
            reward only; a goal env's ``compute_reward`` (HER) does not see it.
        self_margin: As for :class:`SafetyShield`.
    """

    def __init__(
        self, env: gym.Env, margin: float | None = None, w_intervention: float = 0.0, self_margin: float | None = None
    ) -> None:
        super().__init__(env)
        self.shield = SafetyShield(env, margin, self_margin)
        self.w_intervention = checks.number("w_intervention", w_intervention, low=0.0)
        self._obs: Any = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        """Reset the env and keep its observation for the first filter."""
        self._obs, info = self.env.reset(**kwargs)
        return self._obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the env with the shielded action."""
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        safe, changed = self.shield.filter(self._obs, action)
        raw = np.clip(np.asarray(action, dtype=np.float64).reshape(safe.shape), -1.0, 1.0)
        obs, reward, terminated, truncated, info = self.env.step(safe)
        change = float(np.mean((safe - raw) ** 2)) if changed else 0.0
        info["shield"], info["shield_change"] = float(changed), change
        self._obs = obs
        return obs, float(reward) - self.w_intervention * change, terminated, truncated, info
