"""What the paper claims of each ablation (Melo 2022, Appendix D), as the pairs and the trend its statistics test."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

__all__ = ["PaperClaim", "paper_claim"]


@dataclass(frozen=True)
class PaperClaim:
    """
    One ablation's claim.

    :param text: the claim in the paper's words
    :param better: the pairs ``(a, b)`` of variant labels that the claim ranks a above b
    :param ranks: label -> claimed rank (higher: claimed better) for the trend test over the points of an ordered
        study; empty: no trend is claimed
    """

    text: str
    better: tuple[tuple[str, str], ...] = ()
    ranks: dict[str, int] = field(default_factory=dict)


def _increasing(labels: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    """Every pair of ``labels`` (in increasing order of value), the larger above the smaller."""
    return tuple((b, a) for a, b in itertools.combinations(labels, 2))


_WINDOWS = ("1", "5", "10", "25", "50")
_HEADS = ("1", "2", "4", "8")
#: the MuJoCo claims (Appendix D's HalfCheetahVel figures), the default for any env that is not MetaWorld
_MUJOCO: dict[str, PaperClaim] = {
    "tfixup": PaperClaim(
        "without T-Fixup learning collapses to poor gaits early",
        better=(("tfixup", "post_ln"), ("tfixup", "pre_ln"), ("tfixup", "none")),
    ),
    "window": PaperClaim(
        "better from N = 1 to 5, worse for longer windows",
        better=(("5", "1"), *_increasing(("50", "25", "10", "5"))),
        ranks={"1": 1, "5": 4, "10": 3, "25": 2, "50": 1},
    ),
    "layers": PaperClaim(
        "better from 1 to 4-8 layers, less sample-efficient at 12, 12 still stable",
        better=(("4", "1"), ("8", "1"), ("4", "12"), ("8", "12")),
        ranks={"1": 0, "4": 1, "8": 1, "12": 0},
    ),
    "heads": PaperClaim("more heads help slightly", better=_increasing(_HEADS), ranks={h: i for i, h in enumerate(_HEADS)}),
}
#: the MetaWorld claims (Appendix D's ML1-Reach figures)
_METAWORLD: dict[str, PaperClaim] = {
    "tfixup": PaperClaim("no difference (dense reward, easy exploration)"),
    "window": PaperClaim(
        "keeps improving up to N = 50", better=_increasing(_WINDOWS), ranks={n: i for i, n in enumerate(_WINDOWS)}
    ),
}


def paper_claim(study: str, env_id: str) -> PaperClaim:
    """
    The claim an ablation report tests: the paper's ML1-Reach claim on a MetaWorld env where the paper makes one,
    its HalfCheetahVel claim otherwise. Variants outside the paper's values are in no claimed pair and no trend.

    >>> paper_claim("window", "TrMRL-ML1-Reach-Fresh-v0").text
    'keeps improving up to N = 50'
    >>> ("5", "1") in paper_claim("window", "TrMRL-HalfCheetahVel-v0").better
    True

    :param study: an ablation study (``tfixup``, ``window``, ``layers``, ``heads``)
    :param env_id: the env the study ran on
    """
    if ("ML1" in env_id or "ML45" in env_id) and study in _METAWORLD:
        return _METAWORLD[study]
    return _MUJOCO[study]
