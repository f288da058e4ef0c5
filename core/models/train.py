"""The one training loop every learned model of the project reuses, and its checkpoint files.

`train(model, loss_fn, data, config)` runs seeded mini-batch AdamW with an optional cosine learning
rate and gradient clipping; `loss_fn(model, batch, state)` returns a dict of named scalar terms, one
of them "loss" (the one minimised); the others are only logged. `state.fraction` (0 -> 1 over the
run) lets a loss warm up a weight, e.g. a CVAE's KL term.

A checkpoint is one small torch file (state_dict + the model's config as JSON + meta: what data it
saw, the package version, losses, date), written atomically. `load_checkpoint` rebuilds the model
from the saved config and turns a missing, corrupt or stale file into one `UserError` sentence that
says how to rebuild it.
"""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import io
import json
import math
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import torch
from torch import nn

from core.errors import UserError
from core.fileio import write_atomically
from core.paths import ASSETS

MODELS = ASSETS / "models"
MANIFEST = "manifest.json"
CHECKPOINT_FORMAT = "scenemotion-checkpoint"
CHECKPOINT_VERSION = 1

Batch = Any  # a tensor, a tuple of tensors or a dict of tensors: whatever `loss_fn` takes
LossFn = Callable[[nn.Module, Batch, "TrainState"], Mapping[str, torch.Tensor]]


@dataclass
class TrainConfig:
    epochs: int = 10
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 0.0
    seed: int = 0
    log_every: int = 50  # steps between `progress` calls (every epoch end calls it too)
    max_minutes: float | None = None  # stop after this much wall time (the result says so)
    cosine: bool = True  # cosine decay of the learning rate over the planned steps
    min_lr_ratio: float = 0.05  # where the cosine ends, as a share of `lr`
    warmup_steps: int = 0  # linear learning-rate warm-up
    grad_clip: float | None = 1.0  # max global gradient norm; None disables clipping
    drop_last: bool = False  # drop the last incomplete batch of each epoch (tensor data only)
    # A file the run's whole state (weights, optimiser, schedule, epoch, history) is written to at every
    # epoch end and resumed from when it exists: a recipe longer than one sitting goes on where it stopped
    # (`max_minutes` then bounds each sitting). A resumed run sees other batch orders than an unbroken one.
    resume: str | None = None


@dataclass
class TrainState:
    """Where the run is, passed to `loss_fn` and (as a dict) to `progress`."""

    epoch: int
    epochs: int
    step: int
    total_steps: int

    @property
    def fraction(self) -> float:
        """0 at the first step, 1 at the last planned step."""
        return min(1.0, self.step / max(1, self.total_steps - 1))


@dataclass
class TrainResult:
    history: list[dict[str, float]] = field(default_factory=list)  # per-epoch mean of each term
    seconds: float = 0.0
    steps: int = 0
    stopped_early: bool = False  # max_minutes ran out before the last epoch

    @property
    def final(self) -> dict[str, float]:
        return self.history[-1] if self.history else {}


# --- data ---------------------------------------------------------------------------------------


def _length(data) -> int:
    if isinstance(data, torch.Tensor):
        return len(data)
    values = list(data.values()) if isinstance(data, Mapping) else list(data)
    n = {len(v) for v in values}
    if len(n) != 1:
        raise ValueError(f"training tensors disagree on their first dimension: {sorted(n)}")
    return n.pop()


def _take(data, index: torch.Tensor):
    if isinstance(data, torch.Tensor):
        return data[index]
    if isinstance(data, Mapping):
        return {k: v[index] for k, v in data.items()}
    return type(data)(v[index] for v in data)


def _is_tensors(data) -> bool:
    """A tensor, or a tuple or dict of tensors, is a dataset held in memory; a list is a list of batches."""
    if isinstance(data, torch.Tensor):
        return True
    values = data.values() if isinstance(data, Mapping) else data if isinstance(data, tuple) else None
    return values is not None and all(isinstance(v, torch.Tensor) for v in values)


def _epoch_batches(data, config: TrainConfig, generator: torch.Generator) -> Iterable:
    """Shuffled mini-batches of in-memory tensors, or whatever a loader yields."""
    if not _is_tensors(data):
        return data
    n = _length(data)
    order = torch.randperm(n, generator=generator)
    stop = n - n % config.batch_size if config.drop_last and n >= config.batch_size else n
    return (_take(data, order[i:i + config.batch_size]) for i in range(0, stop, config.batch_size))


def _steps_per_epoch(data, config: TrainConfig) -> int:
    if _is_tensors(data):
        n = _length(data)
        return n // config.batch_size if config.drop_last and n >= config.batch_size else math.ceil(n / config.batch_size)
    return len(data)  # a DataLoader (or any sized iterable)


# --- the loop -----------------------------------------------------------------------------------


def train(model: nn.Module, loss_fn: LossFn, data, config: TrainConfig,
          progress: Callable[[dict], None] | None = None) -> TrainResult:
    """Fit `model` in place; returns the per-epoch mean of every term `loss_fn` reports.

    `data` is a tensor, a tuple or dict of tensors sharing their first dimension (shuffled here
    with a generator seeded from `config.seed`), or a sized iterable of batches (a DataLoader or a
    list, used as it is, once per epoch). `torch.manual_seed(config.seed)` also fixes the noise drawn inside `loss_fn`,
    so one seed gives one result, bit for bit, on one machine.
    """
    if config.epochs < 1 or config.batch_size < 1:
        raise ValueError(f"epochs ({config.epochs}) and batch_size ({config.batch_size}) must be at least 1")
    torch.manual_seed(config.seed)
    shuffle = torch.Generator().manual_seed(config.seed)
    per_epoch = _steps_per_epoch(data, config)
    total = max(1, per_epoch * config.epochs)
    optimiser = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)

    def lr_factor(step: int) -> float:
        if step < config.warmup_steps:
            return (step + 1) / config.warmup_steps
        if not config.cosine:
            return 1.0
        t = (step - config.warmup_steps) / max(1, total - config.warmup_steps)
        return config.min_lr_ratio + (1 - config.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * min(1.0, t)))

    schedule = torch.optim.lr_scheduler.LambdaLR(optimiser, lr_factor)
    result = TrainResult()
    start = time.perf_counter()
    deadline = start + 60 * config.max_minutes if config.max_minutes is not None else math.inf
    first_epoch, step, done_before = _resume(config, model, optimiser, schedule, result)
    if first_epoch:
        torch.manual_seed(config.seed + first_epoch)
        shuffle.manual_seed(config.seed + first_epoch)
    model.train()
    try:
        for epoch in range(first_epoch, config.epochs):
            sums: dict[str, float] = {}
            count = 0
            for batch in _epoch_batches(data, config, shuffle):
                state = TrainState(epoch, config.epochs, step, total)
                terms = loss_fn(model, batch, state)
                loss = terms["loss"]
                if not torch.isfinite(loss):
                    raise FloatingPointError(f"training loss became {loss.item()} at epoch {epoch}, step {step}")
                optimiser.zero_grad(set_to_none=True)
                loss.backward()
                if config.grad_clip is not None:
                    nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
                optimiser.step()
                schedule.step()
                for name, value in terms.items():
                    sums[name] = sums.get(name, 0.0) + float(value.detach())
                count += 1
                step += 1
                if progress and config.log_every and step % config.log_every == 0:
                    progress({**asdict(state), "end_of_epoch": False, "seconds": time.perf_counter() - start,
                              "terms": {k: float(v.detach()) for k, v in terms.items()}})
                if time.perf_counter() > deadline:
                    result.stopped_early = True
                    break
            if count:
                result.history.append({k: v / count for k, v in sums.items()})
            if config.resume and not result.stopped_early:
                _save_state(config.resume, model, optimiser, schedule, epoch + 1, step, result,
                            done_before + time.perf_counter() - start)
            if progress:
                progress({"epoch": epoch, "epochs": config.epochs, "step": step, "total_steps": total,
                          "end_of_epoch": True, "seconds": time.perf_counter() - start, "terms": result.final})
            if result.stopped_early:
                break
    finally:
        model.eval()
    result.seconds = done_before + time.perf_counter() - start
    result.steps = step
    return result


def _save_state(path: str, model: nn.Module, optimiser, schedule, epoch: int, step: int, result: TrainResult,
                seconds: float) -> None:
    buf = io.BytesIO()
    torch.save({"model": model.state_dict(), "optimiser": optimiser.state_dict(), "schedule": schedule.state_dict(),
                "epoch": epoch, "step": step, "seconds": seconds, "history": json.dumps(result.history)}, buf)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_atomically({Path(path): buf.getvalue()})


def _resume(config: TrainConfig, model: nn.Module, optimiser, schedule, result: TrainResult) -> tuple[int, int, float]:
    """(first epoch, step, seconds trained before) from config.resume when it holds a run's state."""
    if not config.resume or not Path(config.resume).is_file():
        return 0, 0, 0.0
    try:
        state = torch.load(io.BytesIO(Path(config.resume).read_bytes()), map_location="cpu", weights_only=True)
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimiser"])
        schedule.load_state_dict(state["schedule"])
        result.history = json.loads(state["history"])
    except Exception as exc:  # a state of another model or recipe, or a torn file: start afresh
        raise UserError(f"cannot resume training from {config.resume} ({_short(exc)}); delete it to start "
                        "afresh.") from None
    return int(state["epoch"]), int(state["step"]), float(state["seconds"])


# --- checkpoints --------------------------------------------------------------------------------


def package_version() -> str:
    """The installed scenemotion version and torch's, without asking git."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        ours = version("scenemotion")
    except PackageNotFoundError:
        ours = "unknown"
    return f"scenemotion {ours}, torch {torch.__version__.split('+')[0]}"


def _rebuild_hint(model_cls: type | None) -> str:
    return getattr(model_cls, "rebuild_command", "scenemotion train all")


def save_checkpoint(path: str | Path, model: nn.Module, config, extra_meta: Mapping | None = None) -> Path:
    """Write `model`'s weights, its config dataclass and meta (JSON-able) to `path`, atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = {"model": type(model).__name__, "version": package_version(),
            "date": datetime.now(UTC).isoformat(timespec="seconds"), **(extra_meta or {})}
    payload = {
        "format": CHECKPOINT_FORMAT, "format_version": CHECKPOINT_VERSION, "model": type(model).__name__,
        # JSON strings, so config and meta stay readable without torch and never smuggle objects.
        "config": json.dumps(asdict(config) if dataclasses.is_dataclass(config) else dict(config)),
        "meta": json.dumps(meta, default=float),
        "state_dict": {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()},
    }
    buf = io.BytesIO()
    torch.save(payload, buf)
    write_atomically({path: buf.getvalue()})
    return path


@dataclass
class Checkpoint:
    model: nn.Module  # rebuilt from the saved config, weights loaded, in eval mode
    config: Any  # the model's config dataclass
    meta: dict


def load_checkpoint(path: str | Path, model_cls: type) -> Checkpoint:
    """Rebuild `model_cls(config)` from a file `save_checkpoint` wrote.

    `model_cls` names its config dataclass as `model_cls.config_cls` and may name the command that
    rebuilds its checkpoint as `model_cls.rebuild_command` (quoted in the error sentence).
    """
    path = Path(path)
    hint = f"run `{_rebuild_hint(model_cls)}` to rebuild it"
    if not path.is_file():
        raise UserError(f"model checkpoint {path} is missing; {hint}.")
    try:
        payload = torch.load(io.BytesIO(path.read_bytes()), map_location="cpu", weights_only=True)
        if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
            raise ValueError("not a scenemotion checkpoint")
    except Exception as exc:  # torch raises many types for a truncated or foreign file
        raise UserError(f"model checkpoint {path} is corrupt or not a scenemotion checkpoint ({_short(exc)}); "
                        f"{hint}.") from None
    if payload.get("format_version") != CHECKPOINT_VERSION or payload.get("model") != model_cls.__name__:
        raise UserError(f"model checkpoint {path} holds a {payload.get('model')} in checkpoint format "
                        f"{payload.get('format_version')}, not a {model_cls.__name__} in format "
                        f"{CHECKPOINT_VERSION}; {hint}.")
    try:
        config = model_cls.config_cls(**json.loads(payload["config"]))
        model = model_cls(config)
        model.load_state_dict(payload["state_dict"])
        meta = json.loads(payload["meta"])
    except Exception as exc:  # a config or weights from another version of the model
        raise UserError(f"model checkpoint {path} does not fit this version of {model_cls.__name__} "
                        f"({_short(exc)}); {hint}.") from None
    model.eval()
    return Checkpoint(model, config, meta)


def _short(exc: Exception) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return text if len(text) <= 120 else text[:117] + "..."


def sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def update_manifest(checkpoint: str | Path, entry: Mapping) -> Path:
    """Record one checkpoint in the `manifest.json` beside it (other entries are kept)."""
    checkpoint = Path(checkpoint)
    manifest = checkpoint.parent / MANIFEST
    data = {"about": "Trained checkpoints shipped with scenemotion: what each was trained on and the "
                     "command that rebuilds it.", "models": {}}
    # `train all` trains in parallel processes: the read-modify-write of the shared manifest is exclusive.
    with open(checkpoint.parent / f".{MANIFEST}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if manifest.is_file():
            try:
                data = json.loads(manifest.read_text())
            except json.JSONDecodeError:
                pass  # a broken manifest is rebuilt from this entry on
        data.setdefault("models", {})[checkpoint.name] = {
            "file": checkpoint.name, "sha256": sha256(checkpoint), "bytes": checkpoint.stat().st_size, **entry}
        write_atomically({manifest: (json.dumps(data, indent=2, default=float) + "\n").encode()})
    return manifest


def publish(out_path: str | Path, model: nn.Module, config, result: TrainResult, *, name: str, stage: str,
            command: str, trained_on: Mapping, train_config: TrainConfig, data_seconds: float,
            validation: Mapping | None = None, extra_meta: Mapping | None = None) -> Path:
    """Write a trained model's checkpoint and its manifest entry, with the same record in both: what it
    was trained on, how, for how long, its losses (and validation), the command that rebuilds it."""
    record = {"trained_on": dict(trained_on), "train_config": asdict(train_config),
              "training_seconds": round(result.seconds, 1), "data_seconds": round(data_seconds, 1),
              "steps": result.steps, "stopped_early": result.stopped_early, "final_losses": result.final,
              "command": command, "version": package_version(),
              "date": datetime.now(UTC).isoformat(timespec="seconds")}
    if validation is not None:
        record["validation"] = dict(validation)
    meta = {**record, "first_losses": result.history[0] if result.history else {}, **(extra_meta or {})}
    out_path = Path(out_path)
    save_checkpoint(out_path, model, config, meta)
    update_manifest(out_path, {"model": name, "stage": stage, "config": asdict(config), **record})
    return out_path
