"""The TrMRL transformer: token embedding φ, sinusoidal positions, causal encoder layers and the features extractors."""

from __future__ import annotations

import math

import numpy as np
import torch as th
import torch.nn.functional as F
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from sb3_trmrl.initialization import standard_init_, tfixup_init_
from sb3_trmrl.layout import MASK_KEY, TRANSITIONS_KEY, check_window_space
from sb3_trmrl.utils import check_choice, check_positive_int

__all__ = [
    "LAYER_NORMS",
    "CausalSelfAttention",
    "CurrentTokenExtractor",
    "SinusoidalPositionalEncoding",
    "TFixupEncoderLayer",
    "TrMRLExtractor",
    "TransitionEmbedding",
    "check_binary_mask",
    "check_window",
    "current_index",
]

LAYER_NORMS = (None, "pre", "post")


def check_binary_mask(mask: th.Tensor) -> None:
    """
    Raise a ``ValueError`` unless every mask entry is 0 or 1 (e.g. when VecNormalize normalised the mask).

    :param mask: ``(batch, n_transitions)`` validity mask
    """
    if not bool(((mask == 0) | (mask == 1)).all()):
        raise ValueError(
            f"The {MASK_KEY!r} observation must be 0/1, got values like {mask.flatten()[:5].tolist()!r}: "
            f"normalise only the transitions, VecNormalize(venv, norm_obs_keys=[{TRANSITIONS_KEY!r}])"
        )


def check_window(observations: dict[str, th.Tensor], shape: tuple[int, int] | None = None) -> None:
    """
    Raise a ``ValueError`` for a window the transformer would read wrongly: windows of another shape than ``shape``,
    NaN or inf in the transitions, a mask that is not 0/1 (:func:`check_binary_mask`), all zero (no current token)
    or not right-padded (a 0 before a 1).

    :param observations: window batch
    :param shape: ``(n_transitions, token_dim)`` that the reader was built for (None: any)
    """
    tokens, mask = observations[TRANSITIONS_KEY], observations[MASK_KEY]
    if shape is not None and (tuple(tokens.shape[1:]) != shape or tuple(mask.shape[1:]) != shape[:1]):
        raise ValueError(
            f"Windows of shape {TRANSITIONS_KEY} {tuple(tokens.shape[1:])}, {MASK_KEY} {tuple(mask.shape[1:])} for a"
            f" model built for {shape} and ({shape[0]},): (n_transitions, token_dim) of its observation space"
        )
    if not bool(th.isfinite(tokens).all()):
        rows = (~th.isfinite(tokens)).flatten(1).any(dim=1).nonzero().flatten()[:5].tolist()
        raise ValueError(f"The {TRANSITIONS_KEY!r} observation holds NaN or inf (batch rows {rows!r})")
    check_binary_mask(mask)
    valid = mask.sum(dim=-1)
    if bool((valid == 0).any()):
        raise ValueError(f"A {MASK_KEY!r} row is all zero: every window must hold its current token (the first slot)")
    expected = (th.arange(mask.shape[-1], device=mask.device) < valid[:, None]).to(mask.dtype)
    if not bool((mask == expected).all()):
        row = int((mask != expected).any(dim=-1).nonzero()[0])
        raise ValueError(f"The {MASK_KEY!r} must be right-padded (valid slots first, then zeros), got {mask[row].tolist()!r}")


def current_index(mask: th.Tensor) -> th.Tensor:
    """
    Index of the current (last valid) token of each window.

    :param mask: ``(batch, n_transitions)`` validity mask, right-padded
    :return: ``(batch,)`` long tensor
    """
    return (mask.sum(dim=-1).long() - 1).clamp_(min=0)


class TransitionEmbedding(nn.Module):
    """
    φ: one bias-free linear map of each token to ``d_model`` (the paper code's ``_obs_embedding``; no activation).

    :param token_dim: token length D
    :param d_model: embedding size d
    """

    def __init__(self, token_dim: int, d_model: int) -> None:
        super().__init__()
        self.linear = nn.Linear(token_dim, d_model, bias=False)

    def forward(self, tokens: th.Tensor) -> th.Tensor:
        return self.linear(tokens)


class SinusoidalPositionalEncoding(nn.Module):
    """
    Absolute sinusoidal positions (sin on even, cos on odd dims, base 10000), added to the embeddings.

    :param n_positions: window length N
    :param d_model: embedding size d
    """

    encoding: th.Tensor

    def __init__(self, n_positions: int, d_model: int) -> None:
        super().__init__()
        position = th.arange(n_positions, dtype=th.float32).unsqueeze(1)
        frequency = th.exp(th.arange(0, d_model, 2, dtype=th.float32) * (-math.log(10000.0) / d_model))
        encoding = th.zeros(n_positions, d_model)
        encoding[:, 0::2] = th.sin(position * frequency)
        encoding[:, 1::2] = th.cos(position * frequency)[:, : d_model // 2]
        self.register_buffer("encoding", encoding, persistent=False)

    def forward(self, embeddings: th.Tensor) -> th.Tensor:
        return embeddings + self.encoding


class CausalSelfAttention(nn.Module):
    """
    Multi-head self-attention with a fused QKV projection; position i attends to positions <= i.

    With the right-padded window, this causal mask alone keeps padded slots out of every valid token.

    :param d_model: embedding size d
    :param n_heads: number of heads (must divide d)
    """

    qkv: nn.Linear
    out: nn.Linear

    def __init__(self, d_model: int, n_heads: int) -> None:
        super().__init__()
        if d_model % n_heads != 0:
            raise ValueError(f"n_heads ({n_heads!r}) must divide d_model ({d_model!r})")
        self.n_heads = n_heads
        self.qkv = nn.Linear(d_model, 3 * d_model)
        self.out = nn.Linear(d_model, d_model)

    def forward(self, x: th.Tensor, query_index: th.Tensor | None = None) -> th.Tensor:
        """
        :param x: ``(batch, length, d_model)``
        :param query_index: if given, ``(batch,)`` positions: only these queries are computed (each attending
            to the positions <= its own), and the output is ``(batch, 1, d_model)``
        :return: ``(batch, length, d_model)``, or ``(batch, 1, d_model)`` with ``query_index``
        """
        batch, length, d_model = x.shape
        # (batch, n_heads, length, d_head) each
        q, k, v = self.qkv(x).view(batch, length, 3, self.n_heads, d_model // self.n_heads).permute(2, 0, 3, 1, 4)
        if query_index is None:
            y = F.scaled_dot_product_attention(q, k, v, is_causal=True)
        else:
            rows = th.arange(batch, device=x.device)
            q = q[rows, :, query_index].unsqueeze(2)  # (batch, n_heads, 1, d_head)
            visible = th.arange(length, device=x.device) <= query_index.unsqueeze(1)  # (batch, length)
            y = F.scaled_dot_product_attention(q, k, v, attn_mask=visible[:, None, None, :])
        return self.out(y.transpose(1, 2).reshape(batch, y.shape[2], d_model))


class TFixupEncoderLayer(nn.Module):
    """
    One encoder layer: ``x + MHSA(x)`` then ``x + W2 ReLU(W1 x + b1) + b2``, dropout 0.

    ``layer_norm=None`` is the paper's layer (no LayerNorm, for T-Fixup); ``"post"`` and ``"pre"`` give the
    standard post-/pre-LN layers of the paper's ablation.

    :param d_model: embedding size d
    :param n_heads: number of attention heads
    :param dim_feedforward: FFN hidden size
    :param layer_norm: None, ``"pre"`` or ``"post"``
    """

    attention: CausalSelfAttention
    linear1: nn.Linear
    linear2: nn.Linear

    def __init__(self, d_model: int, n_heads: int, dim_feedforward: int, layer_norm: str | None = None) -> None:
        super().__init__()
        check_choice("layer_norm", layer_norm, LAYER_NORMS)
        self.layer_norm = layer_norm
        self.attention = CausalSelfAttention(d_model, n_heads)
        self.linear1 = nn.Linear(d_model, dim_feedforward)
        self.linear2 = nn.Linear(dim_feedforward, d_model)
        self.norm1: nn.Module = nn.LayerNorm(d_model) if layer_norm else nn.Identity()
        self.norm2: nn.Module = nn.LayerNorm(d_model) if layer_norm else nn.Identity()

    def _feedforward(self, x: th.Tensor) -> th.Tensor:
        return self.linear2(F.relu(self.linear1(x)))

    def forward(self, x: th.Tensor, query_index: th.Tensor | None = None) -> th.Tensor:
        """
        :param x: ``(batch, length, d_model)``
        :param query_index: if given, compute only the output at these ``(batch,)`` positions
        :return: ``(batch, length, d_model)``, or ``(batch, 1, d_model)`` with ``query_index``
        """
        residual = x if query_index is None else x[th.arange(x.shape[0], device=x.device), query_index].unsqueeze(1)
        if self.layer_norm == "pre":
            x = residual + self.attention(self.norm1(x), query_index)
            return x + self._feedforward(self.norm2(x))
        x = residual + self.attention(x, query_index)
        if self.layer_norm == "post":
            x = self.norm1(x)
            return self.norm2(x + self._feedforward(x))
        return x + self._feedforward(x)


class TrMRLExtractor(BaseFeaturesExtractor):
    """
    TrMRL's working-memory encoder (Melo, "Transformers are Meta-Reinforcement Learners", ICML 2022).

    φ embeds each token of the window, sinusoidal positions are added, ``n_layers`` causal encoder layers
    refine them, and the output at the current token is the feature vector. Initialised with T-Fixup
    (:func:`sb3_trmrl.initialization.tfixup_init_`) unless ``tfixup=False``.

    >>> from sb3_trmrl.layout import TransitionLayout
    >>> space = TransitionLayout(obs_dim=2, action_dim=2).observation_space(5)
    >>> extractor = TrMRLExtractor(space, d_model=32, n_heads=4, n_layers=2, dim_feedforward=64)
    >>> window = {key: th.as_tensor(value[None]) for key, value in space.sample().items()}
    >>> extractor(window).shape
    torch.Size([1, 32])

    :param observation_space: the window Dict space (see :mod:`sb3_trmrl.layout`)
    :param d_model: embedding size d
    :param n_heads: attention heads
    :param n_layers: encoder layers L
    :param dim_feedforward: FFN hidden size
    :param tfixup: T-Fixup initialisation (paper) instead of the official code's standard one (Xavier-uniform on every
        encoder matrix, :func:`sb3_trmrl.initialization.standard_init_`)
    :param layer_norm: None (paper), ``"pre"`` or ``"post"``
    """

    def __init__(
        self,
        observation_space: spaces.Dict,
        d_model: int = 128,
        n_heads: int = 16,
        n_layers: int = 4,
        dim_feedforward: int = 512,
        tfixup: bool = True,
        layer_norm: str | None = None,
    ) -> None:
        n_transitions, token_dim = check_window_space(observation_space)
        for name, value in (
            ("d_model", d_model),
            ("n_heads", n_heads),
            ("n_layers", n_layers),
            ("dim_feedforward", dim_feedforward),
        ):
            check_positive_int(name, value)
        check_choice("layer_norm", layer_norm, LAYER_NORMS)
        if not isinstance(tfixup, bool | np.bool_):  # "False" from a config would be truthy: T-Fixup on, silently
            raise ValueError(f"tfixup must be True (T-Fixup, the paper) or False (standard init), got {tfixup!r}")
        if tfixup and layer_norm is not None:
            raise ValueError(
                f"tfixup=True with layer_norm={layer_norm!r}: T-Fixup replaces LayerNorm; use tfixup=False with"
                " layer_norm 'pre' or 'post', or tfixup=True with layer_norm=None"
            )
        super().__init__(observation_space, features_dim=d_model)
        #: (n_transitions, token_dim) of the windows it reads
        self.window_shape = (n_transitions, token_dim)
        self.embedding: TransitionEmbedding = TransitionEmbedding(token_dim, d_model)
        self.positions = SinusoidalPositionalEncoding(n_transitions, d_model)
        self.layers = nn.ModuleList(TFixupEncoderLayer(d_model, n_heads, dim_feedforward, layer_norm) for _ in range(n_layers))
        # Pre-LN stacks end with a LayerNorm (as nn.TransformerEncoder(norm=...) does); the others don't.
        self.final_norm: nn.Module = nn.LayerNorm(d_model) if layer_norm == "pre" else nn.Identity()
        if tfixup:
            tfixup_init_(self)
        else:
            standard_init_(self)

    @property
    def encoder_layers(self) -> list[TFixupEncoderLayer]:
        """The encoder layers, first to last."""
        return [layer for layer in self.layers if isinstance(layer, TFixupEncoderLayer)]

    def encode(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        """
        :param observations: window batch
        :return: transformer outputs at every position, ``(batch, n_transitions, d_model)``
        """
        x = self.positions(self.embedding(observations[TRANSITIONS_KEY]))
        for layer in self.layers:
            x = layer(x)
        return self.final_norm(x)

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        if not self.training:  # rollouts and predict: a bad window would silently misplace the readout
            check_window(observations, self.window_shape)
        # Same result as encode(...)[current index], but the last layer computes only the current token.
        x = self.positions(self.embedding(observations[TRANSITIONS_KEY]))  # (batch, n_transitions, d_model)
        for layer in self.layers[:-1]:
            x = layer(x)
        x = self.layers[-1](x, current_index(observations[MASK_KEY]))  # (batch, 1, d_model)
        return self.final_norm(x.squeeze(1))


class CurrentTokenExtractor(BaseFeaturesExtractor):
    """
    The current raw token ``[s_t, a_{t-1}, r_{t-1}, done_{t-1}]`` (the paper's separate value-function input).

    :param observation_space: the window Dict space
    """

    def __init__(self, observation_space: spaces.Dict) -> None:
        _, token_dim = check_window_space(observation_space)
        super().__init__(observation_space, features_dim=token_dim)

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:
        tokens = observations[TRANSITIONS_KEY]
        index = current_index(observations[MASK_KEY])
        return tokens[th.arange(tokens.shape[0], device=tokens.device), index]  # (batch, token_dim)
