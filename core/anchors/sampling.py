"""Choosing anchors from placement scores: the same-action penalty and sampling (paper §3.3).

Taking the best-scoring placement every time puts every "sit" on the same chair. The paper's two
remedies: cells near anchors already placed for the same action score worse (a Gaussian dip of
`radius` metres and depth `weight`), and the anchor is *sampled* among the top candidates with a
temperature instead of taken as the argmax.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.anchors.placement import YAWS, Placements


@dataclass(frozen=True)
class Choice:
    """One chosen placement: cell, yaw, world position and its (penalised) score."""

    action: str
    cell: tuple[int, int]
    yaw_index: int
    xy: np.ndarray  # (2,) pelvis position over the floor
    yaw: float
    z: float  # vertical offset resting the pose on its support
    score: float


@dataclass(frozen=True)
class SamplingConfig:
    penalty: bool = True
    radius: float = 0.8  # m
    weight: float = 0.95  # 1 = a placed anchor forbids its own spot
    sample: bool = True
    top_k: int = 64
    temperature: float = 0.25


def penalised(placements: Placements, earlier: list[Choice], action: str, config: SamplingConfig) -> np.ndarray:
    """(rows, cols, yaws) scores with the dips of earlier anchors of the same action applied."""
    score = placements.score.copy()
    if not config.penalty:
        return score
    centres = placements.grid.centers()
    for c in earlier:
        if c.action != action:
            continue
        d2 = np.sum((centres - c.xy) ** 2, axis=-1)
        score *= (1 - config.weight * np.exp(-d2 / (2 * config.radius ** 2)))[..., None]
    return score


def _choice(placements: Placements, action: str, flat_index: int, score: np.ndarray) -> Choice:
    i, j, k = np.unravel_index(flat_index, score.shape)
    return Choice(action, (int(i), int(j)), int(k), placements.grid.center_of(np.array([i, j])),
                  float(2 * np.pi * k / YAWS), float(placements.z[i, j, k]), float(score[i, j, k]))


def top_candidates(placements: Placements, action: str, earlier: list[Choice] = (),
                   config: SamplingConfig = SamplingConfig(), count: int = 5, apart: float = 0.3) -> list[Choice]:
    """The `count` best penalised candidates at least `apart` metres from each other (the ghosts a
    viewer shows beside the chosen anchor)."""
    score = penalised(placements, list(earlier), action, config)
    flat = np.nan_to_num(score, nan=-np.inf).ravel()
    out: list[Choice] = []
    for idx in np.argsort(-flat, kind="stable"):
        if not np.isfinite(flat[idx]) or len(out) == count:
            break
        c = _choice(placements, action, int(idx), score)
        if all(np.linalg.norm(c.xy - o.xy) >= apart for o in out):
            out.append(c)
    return out


def choose(placements: Placements, action: str, rng: np.random.Generator, earlier: list[Choice] = (),
           config: SamplingConfig = SamplingConfig()) -> Choice | None:
    """The next anchor for `action` (None when nothing is possible)."""
    score = penalised(placements, list(earlier), action, config)
    flat = np.nan_to_num(score, nan=-np.inf).ravel()
    finite = np.flatnonzero(np.isfinite(flat))
    if not len(finite):
        return None
    if config.sample:
        top = finite[np.argsort(-flat[finite], kind="stable")[:config.top_k]]
        logits = np.log(np.maximum(flat[top], 1e-12)) / config.temperature
        p = np.exp(logits - logits.max())
        pick = int(rng.choice(top, p=p / p.sum()))
    else:
        pick = int(finite[np.argmax(flat[finite])])
    return _choice(placements, action, pick, score)
