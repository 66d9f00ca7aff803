"""``handbridge train``: train one labeling network (RPA, PCA or PalmP), resumable.

Runs on CPU with bf16 autocast and channels_last (fast on AMX CPUs); checkpoints every epoch
to ``<out>/last.pt`` and keeps the best validation epoch in ``<out>/best.pt``; a rerun of the
same command resumes. Validation: User 4 frames with the training corruption (random
rotation, 0-5 occluded, 0-3 ghosts; fixed seed), labels from the minimum-cost matching.
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch

from ..labeling.matching import match
from ..markerset import default_markerset
from .dataset import Batch, load_frames, make_batch
from .network import DOWNSAMPLING, LabelNet

log = logging.getLogger("handbridge.train")
DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "han2018"


@dataclass
class TrainConfig:
    """Everything that defines a training run (saved in the checkpoint and the model card)."""

    method: str
    train_data: list[str]
    val_data: list[str]
    epochs: int = 30
    samples_per_epoch: int = 100_000
    batch_size: int = 256
    lr: float = 2e-3
    weight_decay: float = 1e-4
    channels: tuple[int, ...] = (16, 32, 64)
    convs_per_block: int = 1
    hidden: int = 256
    downsample: str = "pool"
    val_frames: int = 2000
    seed: int = 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of ``handbridge train``."""
    p.add_argument("--method", required=True, choices=["rpa", "pca", "palmp"])
    p.add_argument("--train-data", nargs="+", default=[str(DATA / f"User{i}") for i in (1, 2, 3)])
    p.add_argument("--val-data", nargs="+", default=[str(DATA / "User4")])
    p.add_argument("--out", type=Path, help="run folder (default runs/<method>)")
    p.add_argument("--epochs", type=int, default=TrainConfig.epochs)
    p.add_argument("--samples-per-epoch", type=int, default=TrainConfig.samples_per_epoch)
    p.add_argument("--batch-size", type=int, default=TrainConfig.batch_size)
    p.add_argument("--lr", type=float, default=TrainConfig.lr)
    p.add_argument("--channels", type=int, nargs="+", default=list(TrainConfig.channels))
    p.add_argument("--convs-per-block", type=int, default=TrainConfig.convs_per_block)
    p.add_argument("--hidden", type=int, default=TrainConfig.hidden)
    p.add_argument("--downsample", choices=DOWNSAMPLING, default=TrainConfig.downsample,
                   help="how each block halves the image: max-pool or a stride-2 convolution")
    p.add_argument("--val-frames", type=int, default=TrainConfig.val_frames)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2, help="torch CPU threads")
    p.add_argument("--stop-after", type=int, help="epochs to run in this call (resume later)")
    p.add_argument("--init-from", type=Path, help="checkpoint whose weights start a new schedule")


def build_network(cfg: TrainConfig) -> LabelNet:
    """The network a config describes."""
    return LabelNet(tuple(cfg.channels), cfg.convs_per_block, cfg.hidden, len(default_markerset()),
                    downsample=cfg.downsample)


def batch_accuracy(pred: np.ndarray, batch: Batch) -> tuple[float, float]:
    """(marker accuracy, frame accuracy) of predictions (B, M, 3) by minimum-cost matching."""
    right = total = frames_ok = 0
    for i in range(len(pred)):
        ok = batch.truth[i] >= 0
        obs = batch.observed[i] * batch.mm_per_unit[i]
        visible = np.isfinite(obs).all(axis=1)
        labels = match(pred[i] * batch.mm_per_unit[i], obs[visible]).labels
        truth = batch.truth[i][visible]
        hits = (labels == truth)[truth >= 0]
        right += hits.sum()
        total += ok.sum()
        frames_ok += hits.all()
    return right / max(total, 1), frames_ok / len(pred)


def _predict(net: LabelNet, images: np.ndarray, batch_size: int = 512) -> np.ndarray:
    net.eval()
    out = []
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
        for s in range(0, len(images), batch_size):
            x = torch.from_numpy(images[s : s + batch_size]).to(memory_format=torch.channels_last)
            out.append(net(x).float().numpy())
    return np.concatenate(out)


def train(cfg: TrainConfig, out: Path, threads: int = 2, stop_after: int | None = None,
          init_from: Path | None = None) -> Path:
    """Train (or resume) a network; returns the path of the best checkpoint.

    stop_after: leave after this many epochs in this call (to fit a time slot); a later call
    resumes where this one stopped. init_from: start from that checkpoint's weights with a
    fresh schedule (fine-tuning); ignored when the run folder already has a checkpoint.
    """
    torch.set_num_threads(threads)
    out.mkdir(parents=True, exist_ok=True)
    ms = default_markerset()
    triad = ms.triad_indices
    frames = _cached_frames(cfg.train_data, out / "train_frames.npy")
    val = _cached_frames(cfg.val_data, out / "val_frames.npy")
    val = val[np.linspace(0, len(val) - 1, cfg.val_frames).astype(int)]
    val_batch = make_batch(val, cfg.method, triad, np.random.default_rng(12345))
    log.info("%d training frames, %d validation frames", len(frames), len(val))

    torch.manual_seed(cfg.seed)
    net = build_network(cfg).to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    steps_per_epoch = cfg.samples_per_epoch // cfg.batch_size
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=cfg.lr, total_steps=cfg.epochs * steps_per_epoch, pct_start=0.1
    )
    start, history, best = 0, [], -1.0
    last = out / "last.pt"
    if init_from is not None and not last.exists():
        ck = torch.load(init_from, weights_only=False)
        net.load_state_dict(ck["net"])
        log.info("initialized from %s (a new schedule)", init_from)
    if last.exists():
        ck = torch.load(last, weights_only=False)
        net.load_state_dict(ck["net"])
        opt.load_state_dict(ck["opt"])
        sched.load_state_dict(ck["sched"])
        start, history = ck["epoch"] + 1, ck["history"]
        best = max((h["val_marker_accuracy"] for h in history), default=-1.0)
        log.info("resumed from %s at epoch %d", last, start)
    end = cfg.epochs if stop_after is None else min(cfg.epochs, start + stop_after)
    for epoch in range(start, end):
        rng = np.random.default_rng([cfg.seed, epoch])
        net.train()
        t0, losses = time.perf_counter(), []
        for step in range(steps_per_epoch):
            batch = make_batch(frames[rng.integers(len(frames), size=cfg.batch_size)],
                               cfg.method, triad, rng)
            x = torch.from_numpy(batch.images).to(memory_format=torch.channels_last)
            y = torch.from_numpy(batch.targets)
            with torch.autocast("cpu", dtype=torch.bfloat16):
                loss = torch.nn.functional.smooth_l1_loss(net(x).float(), y, beta=0.02)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            losses.append(loss.item())
            if (step + 1) % 50 == 0:
                log.info("epoch %d step %d/%d loss %.5f", epoch, step + 1, steps_per_epoch,
                         np.mean(losses[-50:]))
        acc, facc = batch_accuracy(_predict(net, val_batch.images), val_batch)
        history.append({"epoch": epoch, "loss": float(np.mean(losses)), "val_marker_accuracy": acc,
                        "val_frame_accuracy": facc, "seconds": time.perf_counter() - t0})
        log.info("epoch %d: loss %.5f val markers %.4f frames %.4f (%.0f s)", epoch,
                 np.mean(losses), acc, facc, time.perf_counter() - t0)
        state = {"net": net.state_dict(), "opt": opt.state_dict(), "sched": sched.state_dict(),
                 "epoch": epoch, "history": history, "config": asdict(cfg)}
        torch.save(state, out / "last.tmp")
        (out / "last.tmp").replace(last)
        if acc > best:
            best = acc
            torch.save(state, out / "best.pt")
        (out / "history.json").write_text(json.dumps(history, indent=1))
    return out / "best.pt"


def _cached_frames(paths: list[str], cache: Path) -> np.ndarray:
    if cache.exists():
        return np.load(cache)
    frames = load_frames(paths, default_markerset())
    np.save(cache, frames)
    return frames


def run(args: argparse.Namespace) -> int:
    """Entry of ``handbridge train``."""
    cfg = TrainConfig(
        method=args.method, train_data=args.train_data, val_data=args.val_data,
        epochs=args.epochs, samples_per_epoch=args.samples_per_epoch,
        batch_size=args.batch_size, lr=args.lr, channels=tuple(args.channels),
        convs_per_block=args.convs_per_block, hidden=args.hidden, downsample=args.downsample,
        val_frames=args.val_frames,
        seed=args.seed,
    )
    best = train(cfg, args.out or Path("runs") / args.method, args.threads, args.stop_after,
                 args.init_from)
    print(f"best checkpoint: {best}")
    return 0
