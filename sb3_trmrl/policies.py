"""TrMRLPolicy: SB3's ActorCriticPolicy with the TrMRL transformer as features extractor, and its presets."""

from __future__ import annotations

import inspect
import math
from functools import partial
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import create_mlp
from stable_baselines3.common.type_aliases import Schedule
from torch import nn

from sb3_trmrl.layout import check_window_space
from sb3_trmrl.schedules import lr_scaled
from sb3_trmrl.torch_layers import CurrentTokenExtractor, TrMRLExtractor
from sb3_trmrl.utils import check_choice

__all__ = ["PRESETS", "VALUE_FUNCTIONS", "TrMRLHeads", "TrMRLPolicy", "effective_policy_kwargs", "register_policy_alias"]

#: Transformer sizes. ``paper_mujoco`` / ``paper_metaworld`` are the paper's (the official repository's README
#: commands); ``cpu`` is ours, small enough for multi-million-step runs on a 2-core CPU.
PRESETS: dict[str, dict[str, int]] = {
    "paper_mujoco": {"d_model": 128, "n_heads": 16, "n_layers": 4, "dim_feedforward": 512},
    "paper_metaworld": {"d_model": 32, "n_heads": 4, "n_layers": 4, "dim_feedforward": 128},
    "cpu": {"d_model": 64, "n_heads": 8, "n_layers": 2, "dim_feedforward": 128},
}

#: ``current_token``: an MLP on the current raw token only (paper: HalfCheetahVel, MetaWorld);
#: ``shared``: the value head reads the policy's transformer (paper: HalfCheetahDir, AntDir);
#: ``separate``: the value function has a transformer of its own.
VALUE_FUNCTIONS = ("current_token", "shared", "separate")


class TrMRLHeads(nn.Module):
    """
    SB3's ``mlp_extractor`` for TrMRL: a policy MLP and a value MLP whose inputs may differ in size.

    :param pi_features_dim: size of the policy features (d_model)
    :param vf_features_dim: size of the value features (d_model, or the token size for ``current_token``)
    :param net_arch: ``dict(pi=[...], vf=[...])`` hidden sizes (paper: 64, 64)
    :param activation_fn: hidden activation (paper: tanh)
    """

    def __init__(
        self, pi_features_dim: int, vf_features_dim: int, net_arch: dict[str, list[int]], activation_fn: type[nn.Module]
    ) -> None:
        super().__init__()
        self.policy_net = nn.Sequential(*create_mlp(pi_features_dim, 0, net_arch["pi"], activation_fn))
        self.value_net = nn.Sequential(*create_mlp(vf_features_dim, 0, net_arch["vf"], activation_fn))
        self.latent_dim_pi = net_arch["pi"][-1] if net_arch["pi"] else pi_features_dim
        self.latent_dim_vf = net_arch["vf"][-1] if net_arch["vf"] else vf_features_dim

    def forward(self, features: th.Tensor) -> tuple[th.Tensor, th.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        return self.policy_net(features)

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.value_net(features)


def _net_arch_dict(net_arch: list[int] | dict[str, list[int]] | None) -> dict[str, list[int]]:
    if net_arch is None:
        return {"pi": [64, 64], "vf": [64, 64]}
    if isinstance(net_arch, dict):
        if set(net_arch) - {"pi", "vf"}:
            raise ValueError(f"net_arch dict keys must be 'pi' and 'vf', got {net_arch!r}")
        arch = {"pi": list(net_arch.get("pi", [])), "vf": list(net_arch.get("vf", []))}
    else:
        arch = {"pi": list(net_arch), "vf": list(net_arch)}
    if any(
        isinstance(size, bool) or not isinstance(size, int | np.integer) or size < 1
        for sizes in arch.values()
        for size in sizes
    ):
        raise ValueError(f"net_arch must list layer sizes (ints >= 1), got {net_arch!r}")
    return arch


class TrMRLPolicy(ActorCriticPolicy):
    """
    TrMRL policy (Melo, "Transformers are Meta-Reinforcement Learners", ICML 2022) for stock SB3 PPO.

    The features extractor is :class:`sb3_trmrl.torch_layers.TrMRLExtractor` (φ + T-Fixup transformer, output
    at the current token); the policy head is a (64, 64) tanh MLP with a state-independent log-std
    initialised to ``log(init_std)``. The transformer's initialisation belongs to the extractor: SB3's
    ``ortho_init`` (off by default) only ever touches the heads. Heads default to the paper's init:
    Xavier-uniform, zero biases, action output gain ``output_weights_scale``.

    :param observation_space: the window Dict space of a ``TrMRL-*`` env
    :param action_space: a Box action space
    :param lr_schedule: learning-rate schedule (given by PPO)
    :param net_arch: hidden sizes of the heads, a list or ``dict(pi=[...], vf=[...])`` (default (64, 64) each)
    :param activation_fn: activation of the heads (paper: tanh)
    :param ortho_init: use SB3's orthogonal init on the heads instead of the paper's Xavier init (with SB3's
        gains, 0.01 for the action layer: ``output_weights_scale`` is then unused)
    :param preset: transformer sizes from :data:`PRESETS`; explicit sizes below override it
    :param d_model: embedding size d
    :param n_heads: attention heads
    :param n_layers: encoder layers L
    :param dim_feedforward: FFN hidden size
    :param tfixup: T-Fixup initialisation (paper); False gives the official code's standard init (Xavier-uniform on
        every encoder matrix, :func:`sb3_trmrl.initialization.standard_init_`)
    :param layer_norm: None (paper), ``"pre"`` or ``"post"`` (the paper's ablation: ``tfixup=False`` + LayerNorm)
    :param init_std: initial policy std (paper: 0.2 HalfCheetahVel, 0.5 Dir/Ant, 1.0 MetaWorld)
    :param value_function: one of :data:`VALUE_FUNCTIONS`
    :param output_weights_scale: Xavier gain of the action output layer (paper: 1.0, 0.01 for Ant and MetaWorld)
    :param value_lr_scale: the value function's learning rate over the policy's (paper: 2.5e-4 / 3e-5 on
        HalfCheetahVel, 1 elsewhere): its own parameters (value MLP and output, and its transformer with
        ``value_function="separate"``) learn at that multiple of SB3's rate (:func:`sb3_trmrl.schedules.lr_scaled`);
        a shared transformer learns at the policy's rate
    :param kwargs: other ``ActorCriticPolicy`` arguments (optimizer_class, optimizer_kwargs, ...)
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        lr_schedule: Schedule,
        net_arch: list[int] | dict[str, list[int]] | None = None,
        activation_fn: type[nn.Module] = nn.Tanh,
        ortho_init: bool = False,
        preset: str = "paper_mujoco",
        d_model: int | None = None,
        n_heads: int | None = None,
        n_layers: int | None = None,
        dim_feedforward: int | None = None,
        tfixup: bool = True,
        layer_norm: str | None = None,
        init_std: float = 1.0,
        value_function: str = "current_token",
        output_weights_scale: float = 1.0,
        value_lr_scale: float = 1.0,
        **kwargs: Any,
    ) -> None:
        check_window_space(observation_space)
        if not isinstance(action_space, spaces.Box):
            raise TypeError(f"TrMRLPolicy supports Box action spaces (a Gaussian head), got {action_space!r}")
        if not (isinstance(activation_fn, type) and issubclass(activation_fn, nn.Module)):
            raise TypeError(f"activation_fn must be a torch.nn.Module class such as nn.Tanh, got {activation_fn!r}")
        check_choice("preset", preset, tuple(PRESETS))
        check_choice("value_function", value_function, VALUE_FUNCTIONS)
        for name, number in (
            ("init_std", init_std),
            ("value_lr_scale", value_lr_scale),
            ("output_weights_scale", output_weights_scale),
        ):
            if isinstance(number, bool) or not isinstance(number, int | float | np.number) or not 0 < number < math.inf:
                raise ValueError(f"{name} must be a finite number > 0, got {number!r}")
        self.value_lr_scale = float(value_lr_scale)
        for owned in ("features_extractor_class", "features_extractor_kwargs", "share_features_extractor", "log_std_init"):
            if kwargs.pop(owned, None) is not None:
                raise ValueError(
                    f"TrMRLPolicy sets {owned!r} itself; use the transformer arguments, value_function or init_std instead"
                )
        sizes = dict(PRESETS[preset])
        for name, value in (
            ("d_model", d_model),
            ("n_heads", n_heads),
            ("n_layers", n_layers),
            ("dim_feedforward", dim_feedforward),
        ):
            if value is not None:
                sizes[name] = value
        self.preset, self.value_function, self.init_std = preset, value_function, float(init_std)
        self.output_weights_scale = float(output_weights_scale)
        self.transformer_kwargs: dict[str, Any] = {**sizes, "tfixup": tfixup, "layer_norm": layer_norm}
        super().__init__(
            observation_space,
            action_space,
            lr_schedule,
            net_arch=_net_arch_dict(net_arch),  # type: ignore[arg-type]
            activation_fn=activation_fn,
            ortho_init=ortho_init,
            log_std_init=math.log(self.init_std),
            features_extractor_class=TrMRLExtractor,
            features_extractor_kwargs=self.transformer_kwargs,
            share_features_extractor=value_function == "shared",
            **kwargs,
        )

    def _build_mlp_extractor(self) -> None:
        if self.value_function == "current_token":
            # Replaces the second transformer SB3 built for the non-shared value function.
            self.vf_features_extractor = CurrentTokenExtractor(self.observation_space)  # type: ignore[arg-type]
        self.mlp_extractor = TrMRLHeads(  # type: ignore[assignment]
            self.pi_features_extractor.features_dim,
            self.vf_features_extractor.features_dim,
            self.net_arch,  # type: ignore[arg-type]
            self.activation_fn,
        )

    def _build(self, lr_schedule: Schedule) -> None:
        ortho_init, self.ortho_init = self.ortho_init, False  # SB3 would re-init the transformer too
        super()._build(lr_schedule)
        self.ortho_init = ortho_init
        if ortho_init:
            for module, gain in ((self.mlp_extractor, np.sqrt(2)), (self.action_net, 0.01), (self.value_net, 1.0)):
                module.apply(partial(self.init_weights, gain=gain))
        else:
            self._xavier_heads()
        if self.value_lr_scale != 1.0:
            self._value_lr_optimizer(lr_schedule)

    def _value_lr_optimizer(self, lr_schedule: Schedule) -> None:
        """Two parameter groups, the value function's with ``lr_scale`` = ``value_lr_scale``."""
        value_modules: list[nn.Module] = [self.mlp_extractor.value_net, self.value_net]  # type: ignore[list-item]
        if self.value_function == "separate":
            value_modules.append(self.vf_features_extractor)
        value_ids = {id(p) for module in value_modules for p in module.parameters()}
        value = [p for p in self.parameters() if id(p) in value_ids]
        rest = [p for p in self.parameters() if id(p) not in value_ids]
        groups = [{"params": rest}, {"params": value, "lr_scale": self.value_lr_scale}]
        self.optimizer = lr_scaled(self.optimizer_class)(groups, lr=lr_schedule(1), **self.optimizer_kwargs)  # type: ignore[call-arg,arg-type]

    @th.no_grad()
    def _xavier_heads(self) -> None:
        """The paper's head init: Xavier-uniform weights, zero biases; action output gain ``output_weights_scale``."""
        gains: list[tuple[nn.Module, float]] = [(module, 1.0) for module in self.mlp_extractor.modules()]
        gains += [(self.action_net, self.output_weights_scale), (self.value_net, 1.0)]
        for linear, gain in gains:
            if isinstance(linear, nn.Linear):
                nn.init.xavier_uniform_(linear.weight, gain=gain)
                nn.init.zeros_(linear.bias)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        for owned in ("features_extractor_class", "features_extractor_kwargs", "share_features_extractor", "log_std_init"):
            data.pop(owned, None)
        data.update(
            preset=self.preset,
            **self.transformer_kwargs,
            init_std=self.init_std,
            value_function=self.value_function,
            output_weights_scale=self.output_weights_scale,
            value_lr_scale=self.value_lr_scale,
        )
        return data


_SIZES = ("d_model", "n_heads", "n_layers", "dim_feedforward")


def effective_policy_kwargs(policy_kwargs: dict[str, Any]) -> dict[str, Any]:
    """
    The :class:`TrMRLPolicy` arguments that ``policy_kwargs`` amounts to: the defaults of its own arguments filled in
    and the preset expanded into its sizes, so that ``preset='cpu'`` and ``preset='cpu', n_heads=8`` compare equal.
    Other arguments (``net_arch``, those passed on to ``ActorCriticPolicy``) are compared as given: two spellings of
    them may compare different, never two different settings equal.

    >>> effective_policy_kwargs({"preset": "cpu", "n_heads": 8}) == effective_policy_kwargs({"preset": "cpu", "tfixup": True})
    True

    :param policy_kwargs: ``policy_kwargs`` of a ``TrMRLPolicy`` model
    :return: the arguments, without ``preset``
    """
    defaults = {
        name: parameter.default
        for name, parameter in inspect.signature(TrMRLPolicy.__init__).parameters.items()
        if parameter.default is not inspect.Parameter.empty
    }
    given = {**defaults, **policy_kwargs}
    sizes = PRESETS[given.pop("preset")]
    return {**given, **{name: sizes[name] if given[name] is None else given[name] for name in _SIZES}}


def register_policy_alias() -> None:
    """Make ``PPO("TrMRLPolicy", env)`` (and ``policy: TrMRLPolicy`` in zoo yaml) resolve to :class:`TrMRLPolicy`."""
    PPO.policy_aliases.setdefault("TrMRLPolicy", TrMRLPolicy)
