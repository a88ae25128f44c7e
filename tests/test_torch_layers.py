"""The transformer: pad invariance, causality, history dependence, current-token readout."""

from __future__ import annotations

import pytest
import torch as th

from sb3_trmrl.layout import MASK_KEY, TRANSITIONS_KEY, TransitionLayout
from sb3_trmrl.torch_layers import CurrentTokenExtractor, TrMRLExtractor, current_index

N, D = 6, 9
SPACE = TransitionLayout(obs_dim=5, action_dim=2).observation_space(N)


def _window(n_valid: list[int], seed: int = 0) -> dict[str, th.Tensor]:
    generator = th.Generator().manual_seed(seed)
    tokens = th.randn(len(n_valid), N, D, generator=generator)
    mask = th.zeros(len(n_valid), N)
    for row, count in enumerate(n_valid):
        mask[row, :count] = 1.0
        tokens[row, count:] = 0.0
    return {TRANSITIONS_KEY: tokens, MASK_KEY: mask}


@pytest.fixture(params=[(None, True), ("pre", False), ("post", False)])
def extractor(request) -> TrMRLExtractor:
    th.manual_seed(0)
    layer_norm, tfixup = request.param
    return TrMRLExtractor(SPACE, d_model=32, n_heads=4, n_layers=3, dim_feedforward=64, tfixup=tfixup, layer_norm=layer_norm)


def test_current_index():
    assert current_index(th.tensor([[1.0, 0, 0], [1, 1, 1], [1, 1, 0]])).tolist() == [0, 2, 1]


def test_pad_invariance(extractor):
    window = _window([1, 3, 6])
    noisy = {key: value.clone() for key, value in window.items()}
    padded = noisy[MASK_KEY] == 0
    noisy[TRANSITIONS_KEY][padded] = 100.0 * th.randn(int(padded.sum()), D)
    th.testing.assert_close(extractor(window), extractor(noisy))


def test_causal_inside_encoder(extractor):
    window = _window([N])
    changed = {key: value.clone() for key, value in window.items()}
    changed[TRANSITIONS_KEY][:, 4:] += 5.0
    before, after = extractor.encode(window), extractor.encode(changed)
    th.testing.assert_close(before[:, :4], after[:, :4])  # earlier positions never see later tokens
    assert not th.allclose(before[:, 4:], after[:, 4:])


def test_output_depends_on_history(extractor):
    window = _window([4])
    changed = {key: value.clone() for key, value in window.items()}
    changed[TRANSITIONS_KEY][:, 0] += 1.0  # the oldest token only
    assert not th.allclose(extractor(window), extractor(changed))


def test_readout_is_current_token(extractor):
    window = _window([2, 5])
    th.testing.assert_close(extractor(window), extractor.encode(window)[[0, 1], [1, 4]])


def test_current_token_extractor():
    window = _window([2, 6])
    out = CurrentTokenExtractor(SPACE)(window)
    th.testing.assert_close(out, window[TRANSITIONS_KEY][[0, 1], [1, 5]])


def test_bad_configuration():
    with pytest.raises(ValueError, match="n_heads"):
        TrMRLExtractor(SPACE, d_model=30, n_heads=4)
    with pytest.raises(ValueError, match="Unknown layer_norm 'mid'"):
        TrMRLExtractor(SPACE, layer_norm="mid")
    with pytest.raises(ValueError, match="n_layers must be an int >= 1, got 0"):
        TrMRLExtractor(SPACE, n_layers=0)


def test_normalised_mask_is_rejected_in_rollouts(extractor):
    window = _window([2])
    window[MASK_KEY] = (window[MASK_KEY] - 0.5) / 0.5  # what VecNormalize would make of it
    extractor.eval()
    with pytest.raises(ValueError, match="norm_obs_keys"):
        extractor(window)


def _reference_forward(extractor: TrMRLExtractor, window: dict[str, th.Tensor]) -> th.Tensor:
    """
    The TrMRL transformer written out from its definition, with the extractor's weights: φ (linear, no bias), sinusoidal
    positions (sin on even dims, cos on odd, position 0 first), post-residual layers of causal multi-head attention and a
    ReLU FFN, optional LayerNorms, output at the current (last valid) token. Any change to one of them breaks the match.
    """
    tokens, mask = window[TRANSITIONS_KEY], window[MASK_KEY]
    batch, length, _ = tokens.shape
    d_model = extractor.embedding.linear.weight.shape[0]
    position = th.arange(length, dtype=th.float32)[:, None]
    dims = th.arange(0, d_model, 2, dtype=th.float32)
    angle = position / 10000.0 ** (dims / d_model)  # (length, d_model / 2)
    encoding = th.zeros(length, d_model)
    encoding[:, 0::2], encoding[:, 1::2] = th.sin(angle), th.cos(angle)
    x = tokens @ extractor.embedding.linear.weight.T + encoding
    causal = th.tril(th.ones(length, length, dtype=th.bool))
    for layer in extractor.encoder_layers:
        attention, n_heads = layer.attention, layer.attention.n_heads

        def attend(h: th.Tensor, attention=attention, n_heads=n_heads) -> th.Tensor:
            q, k, v = (h @ attention.qkv.weight.T + attention.qkv.bias).chunk(3, dim=-1)
            q, k, v = (t.view(batch, length, n_heads, -1).transpose(1, 2) for t in (q, k, v))
            scores = (q @ k.transpose(-1, -2)) / (d_model // n_heads) ** 0.5
            weights = scores.masked_fill(~causal, float("-inf")).softmax(dim=-1)
            y = (weights @ v).transpose(1, 2).reshape(batch, length, d_model)
            return y @ attention.out.weight.T + attention.out.bias

        def feedforward(h: th.Tensor, layer=layer) -> th.Tensor:
            hidden = th.relu(h @ layer.linear1.weight.T + layer.linear1.bias)
            return hidden @ layer.linear2.weight.T + layer.linear2.bias

        if layer.layer_norm == "pre":
            x = x + attend(layer.norm1(x))
            x = x + feedforward(layer.norm2(x))
        else:
            x = layer.norm1(x + attend(x))
            x = layer.norm2(x + feedforward(x))
    x = extractor.final_norm(x)
    current = mask.sum(dim=-1).long() - 1
    return x[th.arange(batch), current]


def test_matches_the_written_out_transformer(extractor):
    """Fails when φ, the positions (removed, sin/cos swapped, reversed), the mask, a layer or the FFN changes."""
    window = _window([1, 3, 6])
    with th.no_grad():
        th.testing.assert_close(extractor(window), _reference_forward(extractor, window), atol=1e-5, rtol=1e-4)
        th.testing.assert_close(
            extractor.encode(window)[[0, 1, 2], [0, 2, 5]], _reference_forward(extractor, window), atol=1e-5, rtol=1e-4
        )


def test_positions_matter():
    """The same tokens at other positions give another output: the encoding is added."""
    th.manual_seed(0)
    model = TrMRLExtractor(SPACE, d_model=32, n_heads=4, n_layers=1, dim_feedforward=64)
    window = _window([N])
    same = {key: value.clone() for key, value in window.items()}
    same[TRANSITIONS_KEY][:] = window[TRANSITIONS_KEY][:, :1]  # one token repeated: only the positions differ
    outputs = model.encode(same)[0]
    assert not th.allclose(outputs[0], outputs[-1], atol=1e-4)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda w: w[TRANSITIONS_KEY].__setitem__((0, 0, 0), float("nan")), "NaN or inf"),
        (lambda w: w[TRANSITIONS_KEY].__setitem__((0, 0, 1), float("inf")), "NaN or inf"),
        (lambda w: w[MASK_KEY].__setitem__(0, 0.0), "all zero"),
        (lambda w: w[MASK_KEY].__setitem__((0, slice(None)), th.tensor([0.0, 0, 1, 1, 0, 0])), "right-padded"),
    ],
)
def test_bad_windows_are_rejected_in_rollouts(extractor, change, message):
    window = _window([3])
    change(window)
    extractor.eval()
    with pytest.raises(ValueError, match=message):
        extractor(window)


@pytest.mark.parametrize(
    "window",
    [
        lambda w: {TRANSITIONS_KEY: w[TRANSITIONS_KEY][..., :-1], MASK_KEY: w[MASK_KEY]},  # another token size
        lambda w: {TRANSITIONS_KEY: w[TRANSITIONS_KEY][:, :-1], MASK_KEY: w[MASK_KEY][:, :-1]},  # another N
    ],
)
def test_windows_of_another_shape_are_named_in_rollouts(extractor, window):
    extractor.eval()
    with pytest.raises(ValueError, match=r"for a model built for \(6, \d+\) and \(6,\)"):
        extractor(window(_window([3])))


def test_tfixup_with_layer_norm_is_refused():
    with pytest.raises(ValueError, match="T-Fixup replaces LayerNorm"):
        TrMRLExtractor(SPACE, tfixup=True, layer_norm="pre")
