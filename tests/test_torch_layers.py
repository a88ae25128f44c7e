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
