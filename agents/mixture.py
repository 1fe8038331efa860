"""A student that can keep several routes: a Gaussian-mixture policy for SB3's PPO.

Where the expert goes round a circle on one side from some states and on the other from
states near them, a single Gaussian fitted to its actions puts its mean between the two,
into the circle. A mixture of ``n_components`` Gaussians, each with its own weight, mean
and spread as functions of the observation, can put one component on each route; its
deterministic action is the mean of the heaviest component, so it commits to one route.

:class:`MixturePolicy` is an ordinary ``ActorCriticPolicy`` (``PPO(MixturePolicy, env,
policy_kwargs={"n_components": 5})``), so the result saves and loads as a PPO zip, and PPO
fine-tunes it (the mixture has no closed-form entropy; SB3 then uses minus the log
likelihood of the sampled actions).
"""

from __future__ import annotations

from typing import Any, TypeVar

import torch as th
from stable_baselines3.common.distributions import CategoricalDistribution, Distribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.preprocessing import get_action_dim
from torch import nn
from torch.distributions import Categorical, Independent, MixtureSameFamily, Normal

__all__ = ["MixtureGaussianDistribution", "MixturePolicy"]

#: Bounds on each component's log standard deviation.
LOG_STD_MIN, LOG_STD_MAX = -6.0, 1.0

SelfMixture = TypeVar("SelfMixture", bound="MixtureGaussianDistribution")


class MixtureGaussianDistribution(Distribution):
    """A mixture of diagonal Gaussians whose parameters all come from one linear head.

    Args:
        action_dim: Size of an action.
        n_components: Number of Gaussians in the mixture.
    """

    def __init__(self, action_dim: int, n_components: int) -> None:
        super().__init__()
        if n_components < 1:
            raise ValueError(f"n_components must be >= 1, got {n_components}")
        self.action_dim, self.n_components = action_dim, n_components
        self.weights: th.Tensor | None = None
        self.means: th.Tensor | None = None
        self.mixture: MixtureSameFamily

    @property
    def n_params(self) -> int:
        """Outputs of the head: a logit, a mean and a log std per component and action entry."""
        return self.n_components * (1 + 2 * self.action_dim)

    def proba_distribution_net(self, latent_dim: int) -> nn.Module:
        """The linear head from the actor's latent code to the mixture's parameters."""
        return nn.Linear(latent_dim, self.n_params)

    def proba_distribution(self: SelfMixture, params: th.Tensor) -> SelfMixture:
        """Set the mixture from the head's output ``(B, n_params)``."""
        k, n = self.n_components, self.action_dim
        logits = params[..., :k]
        means = params[..., k : k + k * n].reshape(*params.shape[:-1], k, n)
        log_std = params[..., k + k * n :].reshape(*params.shape[:-1], k, n).clamp(LOG_STD_MIN, LOG_STD_MAX)
        self.weights, self.means = logits.softmax(-1), means
        components = Independent(Normal(means, log_std.exp()), 1)
        self.mixture = MixtureSameFamily(Categorical(logits=logits), components)
        self.distribution = self.mixture
        return self

    def log_prob(self, actions: th.Tensor) -> th.Tensor:
        """Log likelihood of each action ``(B,)``."""
        return self.mixture.log_prob(actions)

    def entropy(self) -> th.Tensor | None:
        """``None``: a mixture has no closed-form entropy (PPO then estimates it from samples)."""
        return None

    def sample(self) -> th.Tensor:
        """A component drawn by weight, then an action from it."""
        return self.mixture.sample()

    def mode(self) -> th.Tensor:
        """The mean of the heaviest component (one route, not the average of the routes)."""
        assert self.weights is not None and self.means is not None
        best = self.weights.argmax(-1)
        return th.take_along_dim(self.means, best[..., None, None], dim=-2).squeeze(-2)

    def actions_from_params(self, params: th.Tensor, deterministic: bool = False) -> th.Tensor:
        """Actions from the head's output."""
        self.proba_distribution(params)
        return self.get_actions(deterministic=deterministic)

    def log_prob_from_params(self, params: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        """Sampled actions and their log likelihood."""
        actions = self.actions_from_params(params)
        return actions, self.log_prob(actions)


class MixturePolicy(ActorCriticPolicy):
    """SB3's actor-critic MLP policy with a Gaussian-mixture action distribution.

    Args:
        *args: As for ``ActorCriticPolicy``.
        n_components: Number of Gaussians (``>= 1``); 5 by default.
        mean_spread: The component means start spread uniformly over
            ``[-mean_spread, mean_spread]`` so that they can take different routes.
        **kwargs: As for ``ActorCriticPolicy`` (``net_arch`` ...).
    """

    def __init__(self, *args: Any, n_components: int = 5, mean_spread: float = 0.5, **kwargs: Any) -> None:
        if not isinstance(n_components, int) or n_components < 1:
            raise ValueError(f"n_components must be an integer >= 1, got {n_components!r}")
        self.n_components, self.mean_spread = n_components, mean_spread
        super().__init__(*args, **kwargs)

    def _build(self, lr_schedule: Any) -> None:
        mixture = MixtureGaussianDistribution(get_action_dim(self.action_space), self.n_components)
        # SB3 builds a plain linear head (and its initialisation and optimiser) for
        # categorical logits; the mixture's parameters are one linear head too.
        self.action_dist = CategoricalDistribution(mixture.n_params)
        super()._build(lr_schedule)
        self.action_dist = mixture
        self._spread_means()

    def _spread_means(self) -> None:
        """Start the components' means apart (the head's bias), each action entry at random."""
        k, n = self.n_components, get_action_dim(self.action_space)
        head = self.action_net
        assert isinstance(head, nn.Linear)
        with th.no_grad():
            head.bias[k : k + k * n].uniform_(-self.mean_spread, self.mean_spread)

    def _get_action_dist_from_latent(self, latent_pi: th.Tensor) -> Distribution:
        return self.action_dist.proba_distribution(self.action_net(latent_pi))

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data.update(n_components=self.n_components, mean_spread=self.mean_spread)
        return data
