"""What both trainers share: the run folder's set-up and resume, and the epoch loop.

The trainers are GPNet's (:mod:`gpnet.model.train`) and the 6-DOF-GraspNet-style
baseline's (:mod:`gpnet.model.graspnet6dof.train`).  Each brings its network, its per-view
training step (a :class:`ViewStep`) and its validation; :func:`set_up_run` and
:func:`run_epochs` do the rest the same way for both:

* the model is initialised from ``seed`` (or from an ``init`` checkpoint's weights); a
  resumed run reloads model, optimiser and history from ``checkpoints/last.pt``;
* validation holds out whole objects (:func:`split_objects`: ``val_fraction`` of the ids,
  seeded) and at most ``max_val_views`` of their views (seeded);
* epoch ``e`` visits the training views in the order of a generator seeded ``(seed, e)``;
  with several processes each rank takes every N-th view of that order, padded so that all
  ranks take equally many steps;
* step ``s`` samples with a generator seeded by the step's key (:meth:`ViewStep.key`,
  ``(seed, e, s)`` and, for GPNet, the rank) and, with ``yaw_augmentation``, turns its view
  by a yaw (rad, uniform in [0, 2π)) drawn from ``(key, 1)``; a view whose inputs raise
  :class:`~gpnet.errors.InputError` is passed over for the next one of the order (counted in
  the ``skipped_views`` column);
* one optimiser step per view at the scheduled learning rate (:func:`learning_rate`);
* after each epoch rank 0 writes ``checkpoints/last.pt`` (what ``resume`` continues from),
  ``checkpoints/best.pt`` (lowest ``val_total`` so far, ``train_total`` without validation
  views), ``checkpoints/epoch_NNNN.pt`` every ``checkpoint_every`` epochs and at the last
  one, and ``metrics.csv`` (one row per epoch).

A resumed run therefore continues exactly as the uninterrupted one would (same machine, same
thread count).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import math
import os
import platform
import time
from pathlib import Path
from typing import Any, Callable, Iterator, Protocol, Sequence

import numpy as np
import torch

from gpnet import __version__
from gpnet.errors import ConfigError, GpnetError, InputError, RunExistsError  # noqa: F401 (re-exported)
from gpnet.io import atomic_write_text, file_sha256, write_json
from gpnet.model.batch import object_ids_of, open_source
from gpnet.model.checkpoint import load_checkpoint, save_checkpoint

LR_SCHEDULES = ("constant", "cosine")


# ---------------------------------------------------------------------------- optimisation
def make_optimizer(model: torch.nn.Module, lr: float, weight_decay: float) -> torch.optim.Adam:
    """Adam (method §3) over ``model``'s parameters, fused into one kernel where PyTorch has
    one for their device (CPU, CUDA): the same update as the per-tensor loop (to rounding),
    several times faster per step on the small compact model."""
    params = list(model.parameters())
    fused = bool(params) and all(p.device.type in ("cpu", "cuda") and p.dtype.is_floating_point for p in params)
    return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay, fused=fused or None)


def optimizer_step(optimizer: torch.optim.Optimizer, loss: torch.Tensor, lr: float) -> float:
    """Backpropagate ``loss`` and take one optimiser step at learning rate ``lr``; returns ``lr``."""
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    for group in optimizer.param_groups:
        group["lr"] = lr
    optimizer.step()
    return lr


def learning_rate(config, step: int, total_steps: int) -> float:
    """The learning rate of optimiser step ``step`` (0-based) of a run of ``total_steps``.

    ``config``: a trainer's config (``lr``, ``lr_schedule`` of :data:`LR_SCHEDULES`,
    ``lr_min_fraction``): ``lr`` throughout, or a cosine decay from ``lr`` to
    ``lr_min_fraction · lr`` at the last step.
    """
    if config.lr_schedule == "constant" or total_steps <= 1:
        return config.lr
    t = min(max(step / (total_steps - 1), 0.0), 1.0)
    low = config.lr * config.lr_min_fraction
    # a Python float: a numpy scalar in the optimiser's state would make last.pt unreadable
    # under torch.load(weights_only=True), so a cosine run could not be resumed
    return float(low + (config.lr - low) * 0.5 * (1.0 + math.cos(math.pi * t)))


# ---------------------------------------------------------------------------- distributed
@dataclasses.dataclass(frozen=True)
class Dist:
    """This process's place in a torchrun job: ``rank`` of ``world`` processes, on ``device``
    (one process: rank 0 of 1)."""

    rank: int = 0
    world: int = 1
    device: torch.device = torch.device("cpu")

    @property
    def main(self) -> bool:
        """Rank 0: the process that writes the run's files."""
        return self.rank == 0

    def all_sum(self, values: np.ndarray) -> np.ndarray:
        """``values`` (float array) summed over the ranks (float64; ``values`` itself in one process)."""
        if self.world <= 1:
            return values
        import torch.distributed as dist

        t = torch.as_tensor(values, dtype=torch.float64, device=self.device if self.device.type == "cuda" else "cpu")
        dist.all_reduce(t)
        return t.cpu().numpy()

    def barrier(self) -> None:
        """Wait for every rank (nothing in one process)."""
        if self.world > 1:
            import torch.distributed as dist

            dist.barrier()


def init_distributed(device: str) -> Dist:
    """Join the torchrun job of ``WORLD_SIZE`` processes, if any (NCCL on CUDA, each rank on
    its ``LOCAL_RANK`` GPU; gloo on the CPU)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    dev = torch.device(device)
    if world <= 1:
        return Dist(0, 1, dev)
    import torch.distributed as dist

    rank = int(os.environ["RANK"])
    if dev.type == "cuda":
        local = int(os.environ.get("LOCAL_RANK", rank))
        dev = torch.device("cuda", local)
        torch.cuda.set_device(dev)
    if not dist.is_initialized():
        dist.init_process_group("nccl" if dev.type == "cuda" else "gloo")
    return Dist(rank, world, dev)


# ---------------------------------------------------------------------------- data split
def split_objects(object_ids: Sequence[str], val_fraction: float, seed: int) -> tuple[list[str], list[str]]:
    """Held-out validation objects: a seeded ``val_fraction`` of the distinct ids (at least one
    when there are two or more objects and the fraction is positive)."""
    ids = sorted(set(object_ids))
    if val_fraction <= 0 or len(ids) < 2:
        return ids, []
    n_val = min(len(ids) - 1, max(1, int(round(val_fraction * len(ids)))))
    perm = np.random.default_rng([seed, 7]).permutation(len(ids))
    val = sorted(ids[i] for i in perm[:n_val])
    return [i for i in ids if i not in set(val)], val


@dataclasses.dataclass(frozen=True)
class Split:
    """A run's training / validation split: object ids, and view indices into the source
    (``(N,)`` int64, validation ones sorted)."""

    train_objects: list[str]
    val_objects: list[str]
    train_idx: np.ndarray
    val_idx: np.ndarray

    def record(self) -> dict[str, Any]:
        """The split as the run's ``config.json`` records it."""
        return {"train_objects": self.train_objects, "val_objects": self.val_objects,
                "train_views": int(len(self.train_idx)), "val_views": int(len(self.val_idx))}


def split_views(source: Sequence, config) -> Split:
    """Split ``source``'s views by object (:func:`split_objects`, ``config.val_fraction`` and
    ``config.seed``) and keep a seeded ``config.max_val_views`` of the validation views.

    Raises:
        InputError: the source holds no views.
    """
    ids = object_ids_of(source)
    if not ids:
        raise InputError("training data holds no views")
    train_objects, val_objects = split_objects(ids, config.val_fraction, config.seed)
    val_set = set(val_objects)
    train_idx = np.array([i for i, o in enumerate(ids) if o not in val_set], dtype=np.int64)
    val_idx = np.array([i for i, o in enumerate(ids) if o in val_set], dtype=np.int64)
    val_idx = np.sort(val_idx[np.random.default_rng([config.seed, 11]).permutation(len(val_idx))[:config.max_val_views]])
    return Split(train_objects, val_objects, train_idx, val_idx)


# ---------------------------------------------------------------------------- validation
@contextlib.contextmanager
def evaluating(model: torch.nn.Module) -> Iterator[None]:
    """``model`` in eval mode with gradients off for the block; its training mode comes back after."""
    was_training = model.training
    model.eval()
    try:
        with torch.no_grad():
            yield
    finally:
        model.train(was_training)


def validation_inputs(indices: Sequence[int], seed: int, inputs: Callable[[int, np.random.Generator], Any]
                      ) -> Iterator[tuple[int, Any]]:
    """``(i, inputs(i, rng))`` for each validation view ``i`` of ``indices`` (source indices),
    ``rng`` seeded ``(seed, 99, i)`` so that every epoch scores the same samples; a view whose
    inputs raise :class:`~gpnet.errors.InputError` is left out."""
    for i in map(int, indices):
        try:
            got = inputs(i, np.random.default_rng([seed, 99, i]))
        except InputError:
            continue
        yield i, got


# ---------------------------------------------------------------------------- run folder
def depth_noise_of(config):
    """The :class:`gpnet.render.DepthNoise` a trainer's config asks for (``depth_noise``:
    the reader's default sensor model; :func:`set_up_run` seeds it with ``config.seed``), or None."""
    if not getattr(config, "depth_noise", False):
        return None
    from gpnet.render import DepthNoise

    return DepthNoise(enabled=True)


def data_description(data) -> str:
    """How a run's config and checkpoints name its data: the spec itself, or the kind and
    length of a sequence of views."""
    return str(data) if isinstance(data, (str, os.PathLike)) else f"<{type(data).__name__} of {len(data)} views>"


def versions() -> dict[str, str]:
    """The library versions a run records in its ``config.json``."""
    return {"gpnet": __version__, "torch": torch.__version__, "numpy": np.__version__,
            "python": platform.python_version()}


def write_metrics_csv(path: Path, history: list[dict], columns: Sequence[str]) -> None:
    """``metrics.csv``: the ``columns`` of each row of ``history`` (floats to 6 significant
    digits; a key a row lacks is an empty cell), written atomically."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore")
    w.writeheader()
    for row in history:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    atomic_write_text(path, buf.getvalue())


def check_resume(saved: dict, model_cls, model_config, config, data: str) -> None:
    """Refuse to resume the run whose ``config.json`` is ``saved`` with another model config,
    other settings than ``config``'s class lists in ``RESUMABLE_CHANGES``, or other data."""
    if model_cls.from_dict(saved["model"]) != model_config:
        raise ConfigError("resume: the model config differs from the run's config.json")
    old = type(config).from_dict(saved["train"])
    changed = [f.name for f in dataclasses.fields(type(config))
               if getattr(old, f.name) != getattr(config, f.name) and f.name not in config.RESUMABLE_CHANGES]
    if changed:
        raise ConfigError(f"resume: setting(s) {', '.join(changed)} differ from the run's config.json")
    if saved.get("data") != data:
        raise ConfigError(f"resume: data {data!r} differs from the run's {saved.get('data')!r}")


@dataclasses.dataclass
class RunState:
    """What a run carries from epoch to epoch and ``last.pt`` stores: epochs done, optimiser
    steps done, the lowest epoch score so far (``val_total``, else ``train_total``) and the
    metrics rows so far."""

    epoch: int = 0
    step: int = 0
    best: float = float("inf")
    history: list[dict] = dataclasses.field(default_factory=list)

    @classmethod
    def resume(cls, path: Path, model: torch.nn.Module, optimizer: torch.optim.Optimizer, kind: str) -> RunState:
        """Load ``model``'s weights and ``optimizer``'s state from the ``kind`` checkpoint
        ``path`` and return the run's state there."""
        payload = load_checkpoint(path, kind=kind)
        model.load_state_dict(payload["model_state"])
        ts = payload["train_state"]
        optimizer.load_state_dict(ts["optimizer"])
        return cls(ts["epoch"], ts["step"], ts["best"], ts["history"])

    def train_state(self, optimizer: torch.optim.Optimizer, config) -> dict[str, Any]:
        """The ``train_state`` a resumable checkpoint stores (see :mod:`gpnet.model.checkpoint`)."""
        return {"optimizer": optimizer.state_dict(), "epoch": self.epoch, "step": self.step, "best": self.best,
                "history": self.history, "train_config": config.to_dict()}


@dataclasses.dataclass
class Run:
    """A run set up by :func:`set_up_run`: its data, split, model and optimiser (on the
    device, resumed or freshly initialised) and state."""

    out: Path
    data: str                   # data_description(data): stored in config.json and every checkpoint
    source: Sequence            # the views (gpnet.model.batch.open_source)
    split: Split
    model_config: Any
    init: dict | None           # config.json's "init": the path and SHA-256 of the init checkpoint
    model: torch.nn.Module
    optimizer: torch.optim.Optimizer
    state: RunState

    def record(self, config, world: int, device: torch.device) -> dict[str, Any]:
        """The run's ``config.json`` (a trainer may add keys)."""
        return {"model": self.model_config.to_dict(), "train": config.to_dict(), "data": self.data, "init": self.init,
                "split": self.split.record(), "world_size": world, "device": str(device), "versions": versions()}

    def write_config(self, record: dict[str, Any]) -> None:
        """Write ``record`` (:meth:`record`) to ``out/config.json``, creating ``out``."""
        self.out.mkdir(parents=True, exist_ok=True)
        write_json(self.out / "config.json", record)


def _read_run(out: Path, resume: bool) -> dict | None:
    """The ``config.json`` of the run to resume in ``out`` (None for a new run)."""
    if not resume:
        if (out / "checkpoints" / "last.pt").exists():
            raise RunExistsError(out)
        return None
    if not (out / "config.json").is_file() or not (out / "checkpoints" / "last.pt").is_file():
        raise GpnetError(f"resume: {out} holds no run to resume (no config.json / checkpoints/last.pt)")
    return json.loads((out / "config.json").read_text())


def set_up_run(data, out: Path, config, *, model_cls, make_model: Callable[[Any], torch.nn.Module],
               model_config=None, resume: bool = False, init: str | os.PathLike | None = None,
               device: torch.device = torch.device("cpu"), kind: str = "gpnet", records_kind: bool = False,
               init_hint: str = "") -> Run:
    """Everything before the first epoch, the same for both trainers (nothing is written).

    Args:
        data: a data spec (:func:`gpnet.model.batch.open_source`) or a sequence of views.
        out: the run folder; without ``resume`` it must hold no run (:class:`RunExistsError`).
        config: the trainer's config (``seed``, ``lr``, ``weight_decay``, ``val_fraction``,
            ``max_val_views``, ``RESUMABLE_CHANGES``).
        model_cls: the model config's class (``from_dict``); make_model: the network of a config.
        model_config: None: the resumed run's, else the ``init`` checkpoint's, else the defaults.
        resume: continue the run in ``out`` from ``checkpoints/last.pt`` (``init`` is ignored).
        init: a ``kind`` checkpoint whose weights start a new run (the optimiser starts fresh);
            its model config must equal ``model_config`` when that is given (``init_hint`` is
            added to the message).
        kind: the checkpoints' ``model_kind``; records_kind: the run's ``config.json`` names
            it (a run of another kind is not resumed; GPNet's runs predate the field).
    Raises:
        RunExistsError, GpnetError: ``out`` holds a run without ``resume``, or none with it.
        ConfigError: a resumed run's kind, model config, settings or data differ; an
            ``init`` checkpoint's model config differs from ``model_config``.
        InputError: the data holds no views.
    """
    description = data_description(data)
    saved = _read_run(out, resume)
    if saved is not None:
        if records_kind and saved.get("model_kind") != kind:
            raise ConfigError(f"resume: the run is not a {kind} run (its config.json says model_kind "
                              f"{saved.get('model_kind', 'gpnet')!r})")
        model_config = model_config or model_cls.from_dict(saved["model"])
        check_resume(saved, model_cls, model_config, config, description)
    weights = init_record = None
    if init is not None and saved is None:
        payload = load_checkpoint(init, kind=kind)
        init_config = model_cls.from_dict(payload["model_config"])
        if model_config is not None and model_config != init_config:
            raise ConfigError(f"init {init}: the checkpoint's model config differs from the requested one{init_hint}")
        model_config, weights = init_config, payload["model_state"]
        init_record = {"path": str(init), "sha256": file_sha256(init)}
    elif saved is not None:
        init_record = saved.get("init")
    model_config = model_config or model_cls()

    source = open_source(data, noise=depth_noise_of(config), noise_seed=config.seed)
    split = split_views(source, config)
    with torch.random.fork_rng(devices=[]):  # seeded initialisation without touching the caller's generator
        torch.manual_seed(config.seed)
        model = make_model(model_config)
    if weights is not None:
        model.load_state_dict(weights)
    model = model.to(device)
    optimizer = make_optimizer(model, config.lr, config.weight_decay)
    state = RunState.resume(out / "checkpoints" / "last.pt", model, optimizer, kind) if saved is not None else RunState()
    return Run(out, description, source, split, model_config, init_record, model, optimizer, state)


# ---------------------------------------------------------------------------- progress
class _NoProgress:
    enabled = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def progress_bar(enabled: bool):
    """A rich progress bar (``enabled``: whether it shows; rich is imported only then)."""
    if not enabled:
        return _NoProgress()
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    p = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                 TimeElapsedColumn())
    p.enabled = True
    return p


def _tensorboard(folder: Path):
    try:
        from torch.utils.tensorboard import SummaryWriter
    except Exception:  # tensorboard not installed: CSV only
        return None
    return SummaryWriter(str(folder))


# ---------------------------------------------------------------------------- epoch loop
class ViewStep(Protocol):
    """A trainer's training step on one view, as :func:`run_epochs` calls it."""

    #: the loss terms summed into the ``train_*`` columns, ``"total"`` (what is minimised) first
    terms: Sequence[str]
    #: the InputError message when no view of the epoch gives inputs
    unusable: str

    def key(self, epoch: int, step: int) -> list[int]:
        """The seed (ints) of step ``step`` (0-based, within the epoch) of epoch ``epoch``."""

    def inputs(self, view: int, epoch: int, rng: np.random.Generator, yaw: float) -> Any:
        """The step's inputs from view ``view`` of the source, turned by ``yaw`` (rad) about
        world Z, sampled with ``rng``; :class:`~gpnet.errors.InputError` to pass the view over."""

    def loss(self, inputs: Any, key: list[int]) -> dict[str, torch.Tensor]:
        """The loss terms (scalar tensors, at least :attr:`terms`) of ``inputs``; ``key``: the step's seed."""


def _epoch_views(train_idx: np.ndarray, seed: int, epoch: int, dist: Dist) -> np.ndarray:
    """This rank's views of epoch ``epoch`` (source indices, in visiting order)."""
    order = train_idx[np.random.default_rng([seed, epoch]).permutation(len(train_idx))]
    per_rank = -(-len(order) // dist.world)
    padded = np.resize(order, per_rank * dist.world) if len(order) else order  # every rank takes as many steps
    return padded[dist.rank::dist.world]


def _train_epoch(run: Run, step: ViewStep, config, epoch: int, total_steps: int, lr: float, dist: Dist,
                 bar) -> tuple[np.ndarray, float]:
    """One epoch's optimiser steps; returns the sums over the ranks ``[loss terms, steps,
    skipped views]`` and the last step's learning rate (``lr`` without steps)."""
    mine = _epoch_views(run.split.train_idx, config.seed, epoch, dist)
    label = f"epoch {epoch + 1}/{config.epochs}"
    task = bar.add_task(label, total=len(mine)) if bar.enabled else None
    n = len(step.terms)
    sums = np.zeros(n + 2)  # terms, steps, skipped
    run.model.train()
    for s in range(len(mine)):
        key = step.key(epoch, s)
        rng = np.random.default_rng(key)
        yaw = float(np.random.default_rng([*key, 1]).uniform(0.0, 2.0 * np.pi)) if config.yaw_augmentation else 0.0
        inputs = None
        for attempt in range(len(mine)):  # a view that gives no inputs: take the next one
            try:
                inputs = step.inputs(int(mine[(s + attempt) % len(mine)]), epoch, rng, yaw)
                break
            except InputError:
                sums[-1] += 1
        if inputs is None:
            raise InputError(step.unusable)
        terms = step.loss(inputs, key)
        lr = optimizer_step(run.optimizer, terms["total"], learning_rate(config, run.state.step, total_steps))
        run.state.step += 1
        sums[:n] += [float(terms[k].detach()) for k in step.terms]
        sums[n] += 1
        if task is not None:
            bar.update(task, advance=1, description=f"{label} loss {sums[0] / sums[n]:.3f}")
    return dist.all_sum(sums), lr


def _save_epoch(run: Run, config, columns: Sequence[str], row: dict, is_best: bool) -> None:
    """The epoch's files: ``last.pt``, ``best.pt`` when it is the best, ``epoch_NNNN.pt`` when
    due, ``metrics.csv``."""
    folder = run.out / "checkpoints"
    meta = {"metrics": row, "data": run.data}
    save_checkpoint(folder / "last.pt", run.model, run.state.train_state(run.optimizer, config), meta)
    if is_best:
        save_checkpoint(folder / "best.pt", run.model, None, meta)
    epoch = run.state.epoch
    if epoch % config.checkpoint_every == 0 or epoch == config.epochs:
        save_checkpoint(folder / f"epoch_{epoch:04d}.pt", run.model, None, meta)
    write_metrics_csv(run.out / "metrics.csv", run.state.history, columns)


def run_epochs(run: Run, config, step: ViewStep, columns: Sequence[str], *,
               timed_validation: Callable[[], dict] | None = None, validation: Callable[[], dict] | None = None,
               dist: Dist = Dist(), save_before_validation: bool = False, tensorboard: bool = False,
               progress: bool = False, on_epoch: Callable[[dict], None] | None = None) -> dict[str, Any]:
    """Train ``run`` from its state to ``config.epochs`` (module docstring); returns the last
    epoch's metrics row (``{}`` when no epoch was ever run).

    Args:
        run: from :func:`set_up_run`; its state advances and its files are written (rank 0).
        config: the trainer's config (``seed``, ``epochs``, ``yaw_augmentation``,
            ``checkpoint_every``, the learning-rate schedule, ``to_dict``).
        step: the trainer's per-view step; columns: the ``metrics.csv`` columns.
        timed_validation, validation: the epoch's validation metrics (row keys), called on
            every rank after its steps; the row's ``seconds`` is read after
            ``timed_validation`` and before ``validation`` (GPNet's validation losses count
            in it, its inference-distribution metrics and the 6-DOF baseline's validation
            do not).
        dist: this process in a torchrun job (one process: :class:`Dist` ()).
        save_before_validation: also write ``last.pt`` when an epoch's steps end, so that a
            failing validation does not lose the epoch (its metadata's metrics are empty).
        tensorboard: also write each row's numbers to ``out/tensorboard/`` (when the
            ``tensorboard`` package is installed).
        progress: show a progress bar (rank 0); on_epoch: called with each row (rank 0).
    """
    state = run.state
    board = _tensorboard(run.out / "tensorboard") if tensorboard and dist.main else None
    row: dict[str, Any] = state.history[-1] if state.history else {}
    n = len(step.terms)
    total_steps = config.epochs * -(-len(run.split.train_idx) // dist.world)
    lr = learning_rate(config, state.step, total_steps)
    bar = progress_bar(progress and dist.main)
    with bar:
        for epoch in range(state.epoch, config.epochs):
            t0 = time.time()
            sums, lr = _train_epoch(run, step, config, epoch, total_steps, lr, dist, bar)
            state.epoch = epoch + 1
            if save_before_validation and dist.main:
                save_checkpoint(run.out / "checkpoints" / "last.pt", run.model, state.train_state(run.optimizer, config),
                                {"metrics": {}, "data": run.data})
            timed = timed_validation() if timed_validation is not None else {}
            row = {"epoch": epoch + 1, "steps": state.step, "seconds": round(time.time() - t0, 3),
                   "skipped_views": int(sums[-1])}
            row.update({f"train_{k}": float(sums[i] / max(sums[n], 1)) for i, k in enumerate(step.terms)})
            row.update(timed)
            row.update(validation() if validation is not None else {})
            row["lr"] = lr
            state.history.append(row)
            score = float(row.get("val_total", row["train_total"]))
            is_best = score < state.best
            state.best = min(state.best, score)
            if dist.main:
                _save_epoch(run, config, columns, row, is_best)
                if board is not None:
                    for k, v in row.items():
                        if isinstance(v, (int, float)) and k != "epoch":
                            board.add_scalar(k, v, epoch + 1)
                    board.flush()
                if on_epoch is not None:
                    on_epoch(row)
            dist.barrier()
    if board is not None:
        board.close()
    return row


__all__ = ["Dist", "LR_SCHEDULES", "Run", "RunExistsError", "RunState", "Split", "ViewStep", "check_resume",
           "data_description", "evaluating", "init_distributed", "learning_rate", "make_optimizer", "optimizer_step", "progress_bar", "run_epochs",
           "set_up_run", "split_objects", "split_views", "validation_inputs", "versions",
           "write_metrics_csv"]
