"""T-Fixup initialisation of the TrMRL transformer, in one place (and the standard one for the LayerNorm ablation).

T-Fixup (Huang et al., 2020) as the official TrMRL code applies it (Melo 2022, Section 4.3; the official
repository's ``src/garage/torch/policies/gaussian_transformer_encoder_policy.py``), with d = d_model and
L = n_layers:

1. Xavier-uniform on every matrix of the encoder stack (the packed 3d×d QKV, the attention output
   projection, both FFN matrices); QKV and output-projection biases zero, FFN biases PyTorch's default.
2. φ ~ 𝒩(0, d^{-1/2}) (std d^{-1/2}), then × (9L)^{-1/4}.
3. Attention output projection, W1 and W2 × 0.67·L^{-1/4}; the whole packed QKV × 0.67·L^{-1/4}·√2
   (the √2 turns Xavier on the 3d×d matrix into Xavier on each d×d block; equivalently × 0.67·L^{-1/4}
   on separate d×d matrices). Unlike fairseq's T-Fixup, Q and K are scaled too, as in the TrMRL code.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import torch as th
from torch import nn

if TYPE_CHECKING:
    from sb3_trmrl.torch_layers import TrMRLExtractor

__all__ = ["embedding_std", "layer_scale", "standard_init_", "tfixup_init_"]


def embedding_std(d_model: int, n_layers: int) -> float:
    """
    Standard deviation of φ under T-Fixup: d^{-1/2}·(9L)^{-1/4}.

    >>> round(embedding_std(128, 4), 4)
    0.0361
    """
    return d_model**-0.5 * (9 * n_layers) ** -0.25


def layer_scale(n_layers: int) -> float:
    """
    T-Fixup scale of the attention output projection and the FFN matrices: 0.67·L^{-1/4}.

    >>> round(layer_scale(4), 4)
    0.4738
    """
    return 0.67 * n_layers**-0.25


@th.no_grad()
def tfixup_init_(extractor: TrMRLExtractor) -> None:
    """
    Apply T-Fixup in place (formulas in the module docstring).

    :param extractor: the transformer to initialise
    """
    n_layers = len(extractor.layers)
    weight = extractor.embedding.linear.weight  # (d_model, token_dim)
    nn.init.normal_(weight, mean=0.0, std=embedding_std(weight.shape[0], n_layers))
    scale = layer_scale(n_layers)
    for layer in extractor.encoder_layers:
        attention = layer.attention
        nn.init.xavier_uniform_(attention.qkv.weight)
        attention.qkv.weight.mul_(scale * math.sqrt(2.0))
        nn.init.zeros_(attention.qkv.bias)
        nn.init.xavier_uniform_(attention.out.weight)
        attention.out.weight.mul_(scale)
        nn.init.zeros_(attention.out.bias)
        for linear in (layer.linear1, layer.linear2):
            nn.init.xavier_uniform_(linear.weight)
            linear.weight.mul_(scale)  # biases keep PyTorch's default U(±1/√fan_in), as in the paper's code


@th.no_grad()
def standard_init_(extractor: TrMRLExtractor) -> None:
    """
    The official code's initialisation without T-Fixup (``tfixup=False``, the paper's Appendix D.1 ablation):
    Xavier-uniform on every matrix of the encoder stack (the packed QKV as one 3d×d matrix, the attention output
    projection, both FFN matrices), zero attention biases, unscaled; φ and the FFN biases keep ``nn.Linear``'s
    default; LayerNorms are (1, 0).

    :param extractor: the transformer to initialise
    """
    for layer in extractor.encoder_layers:
        attention = layer.attention
        for linear in (attention.qkv, attention.out, layer.linear1, layer.linear2):
            nn.init.xavier_uniform_(linear.weight)
        nn.init.zeros_(attention.qkv.bias)
        nn.init.zeros_(attention.out.bias)
