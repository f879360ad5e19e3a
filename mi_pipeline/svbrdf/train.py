"""Training of the UNet SVBRDF predictors (unet-rgb, unet-rgb-nogeom) with the paper's loss.

One process on the CPU or one GPU; several GPUs with DDP when launched by torchrun
(``WORLD_SIZE`` > 1): every rank trains on its DistributedSampler share, rank 0 validates,
logs and writes files. Output folder:
  OUT/checkpoints/step_XXXXXXXX.safetensors   model weights (with metadata)
  OUT/checkpoints/step_XXXXXXXX.pt            optimizer state, step, epoch, batch in epoch, the
                                              validation history and training seconds so far
  OUT/{arch}-{preset}.safetensors             final weights, loadable by get_predictor
  OUT/metrics.json                            validation PSNR per epoch, loss terms, timing
  OUT/train.log                               the log lines printed during training
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import torch
from torch.utils.data import DataLoader, DistributedSampler, Sampler

from mi_pipeline.dataset.torch_dataset import SVBRDFDataset
from mi_pipeline.svbrdf.loss import SVBRDFLoss
from mi_pipeline.svbrdf.modelio import build_model, load_model, save_model
from mi_pipeline.svbrdf.predictors import pad_to_multiple
from mi_pipeline.svbrdf.unet import decode_output

TRAINABLE = ("unet-rgb", "unet-rgb-nogeom")
MAPS = {"basecolor": slice(0, 3), "roughness": slice(3, 4), "metallic": slice(4, 5)}


@dataclass
class TrainConfig:
    """Configuration of :func:`train`."""

    data: str
    """Dataset folder in the standard layout (dataset.json and one folder per scene; `mi-pipeline dataset`)."""
    out: str = "runs/train"
    """Output folder for checkpoints, final weights, metrics and the log."""
    arch: str = "unet-rgb"
    """Architecture to train: unet-rgb (RGB + depth + normals) or unet-rgb-nogeom (RGB only)."""
    preset: str = "lite"
    """UNet width preset (see svbrdf/unet.py PRESETS): lite, ddpm or paper."""
    epochs: int = 10
    """Number of passes over the training split."""
    max_steps: int | None = None
    """Stop after this many optimizer steps in total (across resumes); None: run all epochs."""
    max_minutes: float | None = None
    """Also stop (with a checkpoint) once the training has run this many minutes in all, across resumes
    (the cosine schedule then decays over this time when it ends before max_steps); None: no time limit."""
    batch_size: int = 8
    """Samples per optimizer step on each process."""
    lr: float = 1e-4
    """Adam learning rate (the peak one under the cosine schedule)."""
    roughness_ssim: float = 0.0
    """Weight (relative to the roughness L1's) of a (1 - SSIM) roughness term; 0 = the paper's loss."""
    roughness_grad: float = 0.0
    """Weight (relative to the roughness L1's) of an L1 term on the roughness map's finite differences; 0 = off."""
    metal_weight: float = 0.0
    """Extra weight of metal pixels in the metallic term (they count 1 + this); 0 = the paper's loss."""
    metal_loss: Literal["l1", "l2", "logmse"] = "l1"
    """Metallic term: l1 (the paper's), l2 (squared error: calibrated metal probabilities) or logmse
    (mean over samples of the log of each one's squared error: the per-view PSNR that tables average)."""
    bf16: bool = False
    """Run forward and backward under bfloat16 autocast (CPUs with AVX-512 BF16 / AMX, recent GPUs)."""
    channels_last: bool = False
    """Keep the model and batches in channels-last memory format (faster convolutions on CPU)."""
    init: str | None = None
    """Weights (.safetensors of the same arch) to start from, for fine-tuning; a checkpoint to resume wins."""
    lr_schedule: str = "constant"
    """constant, or cosine: linear warmup over the first 2% of max_steps, then cosine decay to 0 at max_steps."""
    crop: int | None = 256
    """Side of the random square training crops in pixels; None trains on whole images."""
    hue: float = 0.0
    """Probability of turning a training sample's image and basecolor target by one random hue
    (a rotation about the grey axis), so that colour stops telling roughness and metal; 0 = off."""
    seed: int = 0
    """Seed of initialization, data order and augmentation."""
    resume: bool = False
    """Continue from the latest checkpoint in OUT/checkpoints (without it, OUT must be new or empty)."""
    device: str = "auto"
    """auto (CUDA when available), cpu, cuda or cuda:N; under torchrun each rank takes cuda:LOCAL_RANK."""
    num_workers: int = 0
    """DataLoader worker processes."""
    val_every: int = 1
    """Validate every this many epochs (0: never); always after the last one."""
    checkpoint_every: int = 0
    """Also checkpoint every this many steps (0: at the end of each epoch and of training only)."""
    keep_checkpoints: int = 3
    """Checkpoints kept in OUT/checkpoints (oldest removed first)."""
    log_every: int = 10
    """Write a log line every this many steps."""

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size", "log_every"):
            if getattr(self, name) < 1:
                raise ValueError(f"train: {name.replace('_', '-')} must be >= 1, got {getattr(self, name)}")
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(f"train: max-steps must be >= 1, got {self.max_steps}")
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise ValueError(f"train: max-minutes must be > 0, got {self.max_minutes}")
        if self.crop is not None and self.crop < 16:
            raise ValueError(f"train: crop must be >= 16 pixels (or None), got {self.crop}")
        for name in ("roughness_ssim", "roughness_grad", "metal_weight"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"train: {name.replace('_', '-')} must be >= 0, got {getattr(self, name)}")
        if not self.lr > 0:
            raise ValueError(f"train: lr must be > 0, got {self.lr}")
        if not 0 <= self.hue <= 1:
            raise ValueError(f"train: hue must be a probability in [0, 1], got {self.hue}")


class SkipSampler(Sampler[int]):
    """Yield ``base``'s indices after dropping the first ``skip`` (to resume inside an epoch)."""

    def __init__(self, base: DistributedSampler, skip: int = 0) -> None:
        self.base, self.skip = base, skip

    def __iter__(self) -> Iterator[int]:
        for k, i in enumerate(self.base):
            if k >= self.skip:
                yield i

    def __len__(self) -> int:
        return max(0, len(self.base) - self.skip)


SCHEDULES = ("constant", "cosine")


def learning_rate(config: TrainConfig, step: int, trained_s: float = 0.0) -> float:
    """Learning rate of optimizer step ``step`` (0-based) under ``config.lr_schedule``, after
    ``trained_s`` seconds of training: the cosine follows whichever of max_steps and max_minutes
    is nearer its end, so a time-capped run anneals before the cap stops it."""
    if config.lr_schedule == "constant":
        return config.lr
    warmup = max(1, round(0.02 * config.max_steps))
    if step < warmup:
        return config.lr * (step + 1) / warmup
    progress = (step - warmup) / max(1, config.max_steps - warmup)
    if config.max_minutes is not None:
        progress = max(progress, trained_s / (60.0 * config.max_minutes))
    return config.lr * 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


def _setup_distributed(config: TrainConfig) -> tuple[int, int, torch.device]:
    """(rank, world size, device); initializes the process group under torchrun."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1:
        import torch.distributed as dist

        local = int(os.environ.get("LOCAL_RANK", "0"))
        use_cuda = torch.cuda.is_available() and config.device != "cpu"
        if use_cuda:
            torch.cuda.set_device(local)
        dist.init_process_group(backend="nccl" if use_cuda else "gloo")
        return dist.get_rank(), world, torch.device(f"cuda:{local}" if use_cuda else "cpu")
    if config.device == "auto":
        return 0, 1, torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return 0, 1, torch.device(config.device)


def _checkpoints(folder: Path) -> list[Path]:
    """State files of complete checkpoints (both files present), oldest first."""
    return sorted(p for p in folder.glob("step_*.pt") if p.with_suffix(".safetensors").is_file())


def _save_checkpoint(
    folder: Path, model: torch.nn.Module, optimizer: torch.optim.Optimizer, arch: str, state: dict, keep: int
) -> None:
    """Write step_N.safetensors + step_N.pt (``state`` + optimizer) and keep the newest ``keep``."""
    folder.mkdir(parents=True, exist_ok=True)
    stem = folder / f"step_{state['step']:08d}"
    save_model(model, stem.with_suffix(".safetensors"), arch)
    # Written last, through a rename: a state file marks a complete checkpoint.
    tmp = stem.with_suffix(".pt.tmp")
    torch.save({**state, "optimizer": optimizer.state_dict()}, tmp)
    tmp.replace(stem.with_suffix(".pt"))
    for old in _checkpoints(folder)[:-keep] if keep > 0 else []:
        old.unlink()
        old.with_suffix(".safetensors").unlink(missing_ok=True)


def _forward(model: torch.nn.Module, x: torch.Tensor, multiple: int, training: bool = False) -> torch.Tensor:
    """(B, C, H, W) -> (B, 5, H, W) in [0, 1], padding to the UNet's size multiple and back."""
    h, w = x.shape[-2:]
    return decode_output(model(pad_to_multiple(x, multiple)), straight_through=training)[..., :h, :w]


@torch.no_grad()
def validate(model: torch.nn.Module, loader: DataLoader, device: torch.device, multiple: int) -> dict[str, float]:
    """Masked PSNR (dB) per map over a loader: 10 log10(1 / MSE), MSE pooled over all covered pixels."""
    model.eval()
    sse = {k: 0.0 for k in MAPS}
    count = {k: 0.0 for k in MAPS}
    for batch in loader:
        x, t = batch["input"].to(device), batch["target"].to(device)
        m = batch["mask"].to(device).float()
        pred = _forward(model, x, multiple)
        for k, s in MAPS.items():
            err = (pred[:, s] - t[:, s]) ** 2 * m
            sse[k] += float(err.sum())
            count[k] += float(m.sum()) * (s.stop - s.start)
    model.train()
    return {f"psnr_{k}": 10.0 * math.log10(count[k] / max(sse[k], 1e-12)) if count[k] else float("nan") for k in MAPS}


def train(config: TrainConfig) -> dict:
    """Train ``config.arch`` on ``config.data``; returns the metrics written to OUT/metrics.json ({} on ranks > 0)."""
    from tqdm import tqdm

    if config.arch not in TRAINABLE:
        raise ValueError(
            f"cannot train {config.arch!r}: choose one of {', '.join(TRAINABLE)} "
            "(unet-hf needs hyperfeatures, which the dataset does not store)"
        )
    if config.lr_schedule not in SCHEDULES:
        raise ValueError(f"unknown lr schedule {config.lr_schedule!r}; choose one of {', '.join(SCHEDULES)}")
    if config.lr_schedule == "cosine" and not config.max_steps:
        raise ValueError("the cosine lr schedule needs max_steps (it decays to 0 there)")
    if config.max_minutes is not None and int(os.environ.get("WORLD_SIZE", "1")) > 1:
        raise ValueError("train: max-minutes is for one process (ranks would stop at different steps)")
    out = Path(config.out)
    ckpt_dir = out / "checkpoints"
    if not config.resume and out.is_dir() and any(out.iterdir()):
        raise ValueError(f"{out} is not empty: pass --resume to continue its training, or choose a new --out")
    rank, world, device = _setup_distributed(config)
    main = rank == 0
    log_lines: list[str] = []

    def log(msg: str) -> None:
        if main:
            tqdm.write(msg)
            log_lines.append(msg)
            out.mkdir(parents=True, exist_ok=True)
            with open(out / "train.log", "a") as f:
                f.write(msg + "\n")

    torch.manual_seed(config.seed)
    train_set = SVBRDFDataset(config.data, "train", config.arch, config.crop, augment=True, seed=config.seed,
                              hue=config.hue)
    val_set = SVBRDFDataset(config.data, "val", config.arch)
    if len(train_set) == 0:
        raise ValueError(f"dataset {config.data} has no training samples")
    # Decode every scene into the training cache once, before DataLoader workers start.
    if main:
        train_set.prepare()
        val_set.prepare()

    model = build_model(config.arch, config.preset).to(device)
    if config.channels_last:
        model = model.to(memory_format=torch.channels_last)
    multiple = model.multiple
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr)
    loss_fn = SVBRDFLoss(ssim_r=config.roughness_ssim, grad_r=config.roughness_grad,
                         metal_weight=config.metal_weight, metal_loss=config.metal_loss).to(device)

    # Resume: weights, optimizer, the position in the data order and what the metrics report so far.
    step, epoch, batch_in_epoch = 0, 0, 0
    history: list[dict] = []
    last_loss, trained_s = float("nan"), 0.0
    latest = _checkpoints(ckpt_dir)[-1:] if config.resume else []
    if latest:
        from safetensors.torch import load_file

        state = torch.load(latest[0], map_location="cpu", weights_only=True)
        model.load_state_dict(load_file(str(latest[0].with_suffix(".safetensors"))))
        optimizer.load_state_dict(state["optimizer"])
        step, epoch, batch_in_epoch = state["step"], state["epoch"], state["batch_in_epoch"]
        history, last_loss = state.get("history", []), state.get("last_loss", last_loss)
        trained_s = state.get("trained_s", 0.0)
        log(f"resumed from {latest[0]} at step {step} (epoch {epoch}, batch {batch_in_epoch})")
    elif config.init is not None:
        init, meta = load_model(config.init, config.arch)
        if meta["preset"] != config.preset:
            raise ValueError(f"init weights {config.init} are preset {meta['preset']!r}, not {config.preset!r}")
        model.load_state_dict(init.state_dict())
        log(f"initialized from {config.init}")

    ddp_model = model
    if world > 1:
        from torch.nn.parallel import DistributedDataParallel

        ddp_model = DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)

    log(f"training {config.arch} ({config.preset}) on {len(train_set)} samples, {len(val_set)} val, "
        f"device {device}, world size {world}")
    log(f"loss terms (weights, None = disabled): {loss_fn.loss_terms()}; {loss_fn.lpips_status}")

    metrics: dict = {}
    t0 = time.time()

    def elapsed() -> float:
        """Seconds of training so far, earlier calls of a resumed run included."""
        return trained_s + time.time() - t0

    def position() -> dict:
        """What a checkpoint records beside the weights and the optimizer."""
        return {"step": step, "epoch": epoch, "batch_in_epoch": batch_in_epoch, "history": history,
                "last_loss": last_loss, "trained_s": elapsed()}

    def out_of_time() -> bool:
        return config.max_minutes is not None and elapsed() >= 60.0 * config.max_minutes

    done = (config.max_steps is not None and step >= config.max_steps) or out_of_time()
    while epoch < config.epochs and not done:
        train_set.set_epoch(epoch)
        base = DistributedSampler(train_set, num_replicas=world, rank=rank, shuffle=True, seed=config.seed)
        base.set_epoch(epoch)
        sampler = SkipSampler(base, batch_in_epoch * config.batch_size)
        loader = DataLoader(train_set, batch_size=config.batch_size, sampler=sampler,
                            num_workers=config.num_workers, pin_memory=device.type == "cuda")
        bar = tqdm(loader, desc=f"epoch {epoch + 1}/{config.epochs}", disable=not main, leave=False)
        for batch in bar:
            x, t = batch["input"].to(device), batch["target"].to(device)
            m = batch["mask"].to(device)
            if config.channels_last:
                x = x.contiguous(memory_format=torch.channels_last)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=config.bf16):
                pred = _forward(ddp_model, x, multiple, training=True)
            loss, terms = loss_fn(pred.float(), t, m)
            for group in optimizer.param_groups:
                group["lr"] = learning_rate(config, step, elapsed())
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            step += 1
            batch_in_epoch += 1
            last_loss = loss.item()
            bar.set_postfix(loss=f"{last_loss:.4f}", step=step)
            if step % max(config.log_every, 1) == 0:
                log(f"step {step} loss {last_loss:.5f} " + " ".join(f"{k} {v.item():.4f}" for k, v in terms.items()))
            done = (config.max_steps is not None and step >= config.max_steps) or out_of_time()
            if main and config.checkpoint_every and step % config.checkpoint_every == 0 and not done:
                _save_checkpoint(ckpt_dir, model, optimizer, config.arch, position(), config.keep_checkpoints)
            if done:
                break
        # An epoch is complete once all its batches ran, even when max_steps ended it.
        epoch_finished = batch_in_epoch >= math.ceil(len(base) / config.batch_size)
        if epoch_finished:
            epoch, batch_in_epoch = epoch + 1, 0
        if main:
            last = epoch >= config.epochs or done
            due = config.val_every > 0 and epoch_finished and epoch % config.val_every == 0
            if len(val_set) and (due or last):
                val_loader = DataLoader(val_set, batch_size=config.batch_size, num_workers=config.num_workers)
                psnr = validate(model, val_loader, device, multiple)
                history.append({"epoch": epoch, "step": step, **psnr})
                log(f"validation at step {step} ({epoch} epochs done): "
                    + " ".join(f"{k} {v:.2f} dB" for k, v in psnr.items()))
            _save_checkpoint(ckpt_dir, model, optimizer, config.arch, position(), config.keep_checkpoints)
        if world > 1:
            torch.distributed.barrier()

    if main:
        final = out / f"{config.arch}-{config.preset}.safetensors"
        save_model(model, final, config.arch)
        metrics = {
            "arch": config.arch,
            "preset": config.preset,
            "steps": step,
            "epochs_completed": epoch,
            "final_train_loss": last_loss,
            "validation": history,
            "loss_terms": loss_fn.loss_terms(),
            "lpips": loss_fn.lpips_status,
            "wall_s": elapsed(),
            "weights": str(final),
            "config": dataclasses.asdict(config),
        }
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
        log(f"wrote {final} and {out / 'metrics.json'}")
    if world > 1:
        torch.distributed.destroy_process_group()
    return metrics
