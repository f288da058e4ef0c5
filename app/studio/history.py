"""Every studio edit is a function from one immutable `Request` to the next, and the undo stack holds
the requests themselves: undoing hands the pipeline a request it has seen, so its cache answers with
bit-identical results and nothing is recomputed that was not recomputed before.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from core.body.model import Phenotype
from core.pipeline import STAGES, AnchorEdit, Request, StageSettings
from core.planning.constraints import Constraint

HISTORY_LIMIT = 200


def request_key(r: Request) -> tuple:
    """A hashable, comparable stand-in for a request (masks are arrays, which `==` cannot compare)."""
    masks = tuple((c.mode, np.shape(c.mask), np.packbits(np.asarray(c.mask, bool)).tobytes()) for c in r.constraints)
    return replace(r, constraints=()), masks


def revised(prev: Request | None, actions: tuple[str, ...], seeds: dict[str, int],
            samples: dict[str, int], body: Phenotype = Phenotype(), clean_up: bool = False) -> Request:
    """The request after the Pipeline panel's fields changed: edits and choices that refer to anchors
    which no longer exist (other actions, new anchor samples) go; choices beyond K are clamped. A new
    body shape keeps the moves (the moved anchors re-seat on the new body). `clean_up` post-optimises
    anchors and motions (what `synth --optimise` does)."""
    if prev is None:
        return Request(actions, *(StageSettings(seeds[k], samples[k]) for k in STAGES), body=body,
                       optimise_anchors=clean_up, optimise_motion=clean_up)
    same_actions = prev.actions == actions
    new_anchors = not same_actions or (seeds["anchors"], samples["anchors"]) != (prev.anchors.seed,
                                                                                 prev.anchors.samples)
    stages = []
    for k in STAGES:
        old: StageSettings = getattr(prev, k)
        choice = tuple(min(c, samples[k] - 1) for c in old.choice) if same_actions else ()
        stages.append(StageSettings(seeds[k], samples[k], choice))
    return replace(prev, actions=actions, anchors=stages[0], paths=stages[1], motion=stages[2],
                   edits=() if new_anchors else prev.edits, body=body, optimise_anchors=clean_up,
                   optimise_motion=clean_up)


def with_anchor_edit(r: Request, index: int, xy: tuple[float, float], yaw: float) -> Request:
    """Anchor `index` moved (one edit per anchor: a later move replaces the earlier one)."""
    edit = AnchorEdit(index, (float(xy[0]), float(xy[1])), float(yaw))
    edits = sorted([e for e in r.edits if e.index != index] + [edit], key=lambda e: e.index)
    return replace(r, edits=tuple(edits))


def with_choice(r: Request, stage: str, item: int, k: int) -> Request:
    """Alternative `k` chosen for item `item` of `stage`; choosing another anchor drops its move."""
    s: StageSettings = getattr(r, stage)
    choice = list(s.choice) + [0] * max(0, item + 1 - len(s.choice))
    choice[item] = k
    r = replace(r, **{stage: replace(s, choice=tuple(choice))})
    if stage == "anchors":
        r = replace(r, edits=tuple(e for e in r.edits if e.index != item))
    return r


def with_constraints(r: Request, constraints: tuple[Constraint, ...]) -> Request:
    return replace(r, constraints=constraints)


class History:
    """Linear undo/redo over committed requests, each with the sentence that said what the edit was;
    a new commit after undos drops the redo branch."""

    def __init__(self) -> None:
        self.past: list[tuple[Request, str]] = []
        self.future: list[tuple[Request, str]] = []  # the next redo last
        self.current: Request | None = None
        self.label = ""

    def push(self, r: Request, label: str = "") -> bool:
        """Make `r` current; False (and nothing changes) when it equals the current request."""
        if self.current is not None and request_key(self.current) == request_key(r):
            return False
        if self.current is not None:
            self.past.append((self.current, self.label))
            del self.past[:-HISTORY_LIMIT]
        self.current, self.label, self.future = r, label, []
        return True

    def undo(self) -> Request | None:
        if not self.past:
            return None
        self.future.append((self.current, self.label))
        self.current, self.label = self.past.pop()
        return self.current

    def redo(self) -> Request | None:
        if not self.future:
            return None
        self.past.append((self.current, self.label))
        self.current, self.label = self.future.pop()
        return self.current

    def labels(self) -> list[str]:
        """Every step's sentence, oldest first; step len(past) is the current one."""
        current = [self.label] if self.current is not None else []
        return [label for _, label in self.past] + current + [label for _, label in reversed(self.future)]

    def go(self, step: int) -> Request | None:
        """Undo or redo until step `step` of labels() is current; None when it already is or is no step."""
        here = len(self.past)
        if step == here or not 0 <= step < len(self.labels()):
            return None
        for _ in range(abs(step - here)):
            (self.undo if step < here else self.redo)()
        return self.current
