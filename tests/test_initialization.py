"""T-Fixup and standard-init weight statistics against the formulas of sb3_trmrl.initialization."""

from __future__ import annotations

import math

import pytest
import torch as th

from sb3_trmrl.initialization import embedding_std, layer_scale
from sb3_trmrl.layout import TransitionLayout
from sb3_trmrl.torch_layers import TrMRLExtractor

SPACE = TransitionLayout(obs_dim=17, action_dim=6).observation_space(5)


def _xavier_bound(weight: th.Tensor) -> float:
    fan_out, fan_in = weight.shape
    return math.sqrt(6.0 / (fan_in + fan_out))


def test_constants_match_paper_values():
    assert embedding_std(128, 4) == pytest.approx(128**-0.5 * 36**-0.25)
    assert embedding_std(128, 4) == pytest.approx(0.0361, abs=1e-4)
    assert embedding_std(32, 4) == pytest.approx(0.0722, abs=1e-4)
    assert layer_scale(4) == pytest.approx(0.474, abs=1e-3)
    assert layer_scale(4) * math.sqrt(2) == pytest.approx(0.67, abs=1e-6)


@pytest.mark.parametrize(("d_model", "n_heads", "n_layers", "ffn"), [(128, 16, 4, 512), (32, 4, 4, 128), (64, 8, 2, 128)])
def test_tfixup_statistics(d_model, n_heads, n_layers, ffn):
    th.manual_seed(0)
    extractor = TrMRLExtractor(SPACE, d_model, n_heads, n_layers, ffn, tfixup=True)
    phi = extractor.embedding.linear.weight
    assert extractor.embedding.linear.bias is None
    assert phi.mean().item() == pytest.approx(0.0, abs=3 * embedding_std(d_model, n_layers) / math.sqrt(phi.numel()) + 1e-4)
    assert phi.std().item() == pytest.approx(embedding_std(d_model, n_layers), rel=0.1)
    scale = layer_scale(n_layers)
    for layer in extractor.layers:
        qkv = layer.attention.qkv.weight  # packed (3d, d)
        for weight, factor in (
            (qkv, scale * math.sqrt(2)),
            (layer.attention.out.weight, scale),
            (layer.linear1.weight, scale),
            (layer.linear2.weight, scale),
        ):
            bound = _xavier_bound(weight) * factor
            assert weight.abs().max().item() <= bound + 1e-7
            # Uniform(-a, a) has std a/√3.
            assert weight.std().item() == pytest.approx(bound / math.sqrt(3), rel=0.05)
        # Each d×d block of the packed QKV is Xavier(d×d) × 0.67·L^-1/4, i.e. the same as separate projections.
        for block in qkv.chunk(3, dim=0):
            assert block.std().item() == pytest.approx(math.sqrt(6 / (2 * d_model)) * scale / math.sqrt(3), rel=0.07)
        assert th.all(layer.attention.qkv.bias == 0) and th.all(layer.attention.out.bias == 0)
        assert layer.linear1.bias.abs().max().item() <= 1 / math.sqrt(d_model)
        assert layer.linear1.bias.abs().max().item() > 0  # PyTorch's default, as in the paper's code


def test_standard_init_with_layer_norm_differs():
    th.manual_seed(0)
    extractor = TrMRLExtractor(SPACE, 32, 4, 4, 128, tfixup=False, layer_norm="post")
    phi_std = extractor.embedding.linear.weight.std().item()
    assert phi_std != pytest.approx(embedding_std(32, 4), rel=0.2)  # nn.Linear default: U(±1/√fan_in)
    assert all(isinstance(layer.norm1, th.nn.LayerNorm) for layer in extractor.layers)
    qkv = extractor.layers[0].attention.qkv.weight
    assert qkv.std().item() == pytest.approx(_xavier_bound(qkv) / math.sqrt(3), rel=0.05)


@pytest.mark.parametrize("layer_norm", [None, "pre", "post"])
def test_standard_init_is_xavier_on_every_matrix(layer_norm):
    """tfixup=False: the official code's Xavier-uniform on QKV (one 3d×d matrix), output and both FFN matrices."""
    th.manual_seed(0)
    extractor = TrMRLExtractor(SPACE, 128, 16, 4, 512, tfixup=False, layer_norm=layer_norm)
    for layer in extractor.layers:
        for weight in (layer.attention.qkv.weight, layer.attention.out.weight, layer.linear1.weight, layer.linear2.weight):
            bound = _xavier_bound(weight)
            assert weight.abs().max().item() <= bound + 1e-7
            assert weight.std().item() == pytest.approx(bound / math.sqrt(3), rel=0.05)
        assert th.all(layer.attention.qkv.bias == 0) and th.all(layer.attention.out.bias == 0)
    # d = 128: Xavier on the output projection has std √(2/256) = 0.088, not nn.Linear's default 1/√(3·128) = 0.051
    assert extractor.layers[0].attention.out.weight.std().item() == pytest.approx(0.088, rel=0.05)
