"""The training loop, both stages, weakly supervised.

Stage 1 ("depth") reads like the method: sample nearby-view triplets,
predict the target's depth and mask, synthesise the target from each
neighbour by inverse warp, compute L_ph (+ L_per), L_smooth and L_m, step.
Stage 2 ("nocs") starts from a stage-1 run: T_cano per training view from
C3DPO and the network's own depth (draco_cli.canon), then L_nocs = L_geo +
L_ph + L_per + L_smooth on the NOCS branch (which sees detached features, so
only L_nocs trains it) while depth and mask keep their losses. Each epoch
validates on the val split against ground truth (read only there, for
measurement); checkpoints are atomic.
The "supervised" stage is the baseline of the paper's table (X-NOCS-like),
not DRACO: as stage 2, but the NOCS branch learns by L1 from the
ground-truth NOCS of the training views, the one place ground truth enters
training.

Runs on one CPU, on a CUDA GPU when present, and under torchrun
(DistributedDataParallel: gloo on CPU, NCCL on GPUs).
"""
from __future__ import annotations

import copy
import io
import json
import os
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist

from .. import files
from ..conventions import foreground
from ..dataset import DatasetError, load_dataset
from ..metrics import depth_errors, mask_overlap
from ..geometry.similarity import FrameFit
from . import NOCS_STAGES, STAGES, losses, nocs_only_problem
from .data import (ISOLATION_JOINED, ISOLATION_SPREAD, ViewStore, isolation_inputs,
                   make_batch, triplets)
from .imagenet import load_imagenet
from .nets import DracoNet, NetConfig
from . import warp
from .warp import inverse_warp


@dataclass
class TrainConfig:
    """Stage-1 defaults; one comment per key."""

    data: str = ""                    # dataset folder (draco-synth/1)
    out: str = "runs/stage1"          # run folder: config, checkpoints, metrics
    stage: str = "depth"              # "depth" (stage 1), "nocs" (stage 2, needs init + c3dpo)
                                      # or "supervised" (baseline: GT NOCS, needs init)
    epochs: int = 20                  # paper: 20 epochs of depth + mask first
    batch_size: int = 8               # triplets per step (per process under torchrun)
    lr: float = 2e-4                  # Adam; paper 5e-6 is for an ImageNet-initialised encoder
    lr_encoder: float = 0.0           # Adam lr of the encoder alone (0 = lr)
    decay_at: tuple[float, ...] = (0.5, 0.75, 0.9)  # x0.1 at these fractions (paper: 10/15/18 of 20)
    w_photometric: float = 1.0        # L_ph weight (authors' code)
    w_smooth: float = 0.05            # L_smooth weight, on mean-normalised depth
    w_mask: float = 0.3               # L_m (BCE) weight
    w_perceptual: float = 0.0         # L_per weight (0 = off, see docs/RESULTS.md)
    vgg_weights: str = ""             # torchvision VGG-16 state dict; empty = fixed random
    jitter: float = 0.2               # colour jitter strength (same for a whole triplet)
    seed: int = 0                     # everything random derives from it
    order_seed: int | None = None     # the batches' order and jitter alone (None = seed): runs
                                      # from one init that differ only in the data they meet
    checkpoint_every: int = 500       # steps between checkpoints
    max_steps: int = 0                # stop after this many steps (0 = all epochs; tests)
    val_every_view: int = 5           # validate on every k-th view of the val instances
    device: str = "auto"              # auto | cpu | cuda
    threads: int = 0                  # torch CPU threads (0 = all cores)
    net: dict = field(default_factory=dict)  # NetConfig overrides
    imagenet: str = ""                # MobileNetV2 ImageNet state dict the encoder starts
                                      # from (train.imagenet; not with init); "" = random
    # Stage 2 (nocs).
    init: str = ""                    # stage-1 checkpoint to start from
    c3dpo: str = ""                   # c3dpo.pt of `draco train --stage c3dpo`
    canon_mode: str = "instance"      # T_cano per "instance" (ours) or per "view" (paper)
    lr_nocs: float = 5e-4             # Adam lr of the NOCS branch (lr: depth and mask)
    w_geo: float = 1.0                # L_geo: neighbours' NOCS warped into the target
    w_nocs_photometric: float = 1.0   # L_ph between NOCS and N_depth
    w_nocs_smooth: float = 0.3        # edge-aware smoothness of NOCS (authors' code)
    w_nocs_perceptual: float = 0.0    # L_per between NOCS and N_depth (uses the VGG of L_per)
    nocs_trains_encoder: bool = False  # L_nocs also updates the encoder (at lr), not only
                                      # the NOCS branch: features for canonical orientation
    nocs_only: bool = False           # train the NOCS branch alone: the encoder, depth and
                                      # mask stay as loaded (their losses are still logged)
    isolate: float = 0.0              # share of the targets the network sees greyed outside a
                                      # perturbed training mask (data.isolation_inputs): a
                                      # model for the isolating pass, whose second pass's
                                      # maps then replace the first's (its card says so);
                                      # the losses still compare the images as rendered
    isolate_spread: float = ISOLATION_SPREAD  # its widest reach past the outline (of H)
    isolate_joined: float = ISOLATION_JOINED  # the share of those with a region joined
    isolate_source: str = "mask"      # whose foreground is kept: "mask", the training mask
                                      # perturbed; "init", the --init network's own (frozen,
                                      # calibrated as its card would be), as the shipped first
                                      # pass gives it at test time (no region joined then)
    # Speed (issue 12 item 5, docs/RESULTS.md "Training throughput"); none of these changes
    # what is learned beyond rounding noise, and checkpoints hold float32 weights either way.
    precision: str = "auto"           # "bf16": the network's forward under bfloat16 autocast
                                      # (heads, warps, losses, optimizer in float32); "fp32";
                                      # "auto" = bf16 where the CPU has bf16 instructions
                                      # (AVX512-BF16 / AMX) or the GPU supports it, else fp32
    channels_last: bool = True        # NHWC memory for the network and its input images
    compile: bool = True              # torch.compile the losses and warps (~30 s once per
                                      # run; the network stays eager: inductor's convolutions
                                      # measured slower than eager bf16 ones here)
    fused_adam: bool = True           # torch's fused Adam kernel (CPU and CUDA)
    prefetch: bool = False            # build the next batch in a thread beside the step
                                      # (slower on 2 cores: it competes with the step)

    def to_dict(self) -> dict:
        return asdict(self)


def resolve_precision(precision: str, device: torch.device) -> str:
    """"bf16" or "fp32" for TrainConfig.precision on this device ("auto": bf16 where the
    hardware has it; emulated bf16 on an older CPU is slower than float32)."""
    if precision not in ("auto", "bf16", "fp32"):
        raise ValueError(f"precision: expected auto, bf16 or fp32, got {precision!r}")
    if precision != "auto":
        return precision
    if device.type == "cuda":
        return "bf16" if torch.cuda.is_bf16_supported() else "fp32"
    return "bf16" if torch.backends.mkldnn.is_available() and \
        torch.ops.mkldnn._is_mkldnn_bf16_supported() else "fp32"


def _compiled(fn):
    """torch.compile(fn), falling back to fn (with a warning) where compiling fails, e.g.
    without a C++ compiler."""
    compiled = torch.compile(fn)
    state = {"fn": None}

    def call(*args):
        if state["fn"] is not None:
            return state["fn"](*args)
        try:
            res = compiled(*args)
            state["fn"] = compiled
        except Exception as e:  # noqa: BLE001: any compiler failure; eager is the same maths
            warnings.warn(f"torch.compile failed ({type(e).__name__}: {str(e)[:200]}); "
                          "training the losses eagerly")
            state["fn"] = fn
            res = fn(*args)
        return res

    return call


def rank_batches(perm: np.ndarray, rank: int, world: int, batch_size: int
                 ) -> list[np.ndarray]:
    """This rank's batches of one epoch's permutation perm. Every rank gets len(perm) //
    world items (the last len(perm) % world are dropped, other ones each epoch), so all
    ranks take the same steps per epoch: with uneven shards the shorter one could run out
    of batches before the epoch's last step, and its rank then looped without stepping
    while the others waited for it in the all-reduce."""
    per_rank = len(perm) // world
    shard = perm[:per_rank * world][rank::world]
    return [shard[b:b + batch_size] for b in range(0, per_rank, batch_size)]


def _rank() -> tuple[int, int]:
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


class Trainer:
    def __init__(self, cfg: TrainConfig, resume: bool = False, canon_progress=None):
        """canon_progress(done, total): called while stage nocs computes T_cano (minutes
        for thousands of views; skipped when OUT/canon.npz already holds it)."""
        self.cfg = cfg
        self.out = Path(cfg.out)
        self._setup_distributed()
        self.rank, self.world = _rank()
        torch.manual_seed(cfg.seed)
        np.random.seed(cfg.seed)
        self._order_seed = cfg.seed if cfg.order_seed is None else cfg.order_seed
        if cfg.threads:
            torch.set_num_threads(cfg.threads)
        self.device = self._device()
        info = load_dataset(cfg.data)
        self.info = info
        # The network predicts depth for the dataset's reference camera; views
        # with their own field of view (randomized framing) scale it by fx / fx_ref.
        self.f_ref = info.reference_focal
        supervised = cfg.stage == "supervised"
        self.train = ViewStore.load(info, info.split("train"), ground_truth=supervised)
        self.train.depth = None     # the supervised baseline reads GT NOCS, never GT depth
        self.trips = triplets(self.train)
        if not len(self.trips):
            raise DatasetError(f"{cfg.data}: the train split has no triplets of nearby views")
        val_names = info.split("val") or info.split("test")
        self.val = ViewStore.load(info, val_names, ground_truth=True) if val_names else None
        if cfg.stage not in STAGES:
            raise ValueError(f"stage: expected one of {STAGES}, got {cfg.stage!r}")
        init = torch.load(cfg.init, map_location="cpu", weights_only=False) if cfg.init else None
        net_cfg = {**(init["net"] if init else {}), **cfg.net}
        self.net = DracoNet(NetConfig(**{k: tuple(v) if isinstance(v, list) else v
                                         for k, v in net_cfg.items()})).to(self.device)
        if cfg.imagenet:
            if init or self.net.cfg.encoder != "mobilenetv2":
                raise ValueError("imagenet: for a fresh mobilenetv2 encoder only (no init)")
            load_imagenet(self.net.encoder, cfg.imagenet)
        if init:
            fresh = self._nocs_branch_state() if supervised else {}
            self.net.load_state_dict(init["model"])
            # The baseline learns NOCS from ground truth alone: whatever NOCS branch the
            # init checkpoint has (a DRACO stage-2 model's) is replaced by a fresh one.
            self.net.load_state_dict(fresh, strict=False)
        if cfg.stage == "nocs":     # one report of it, rank 0's (as the steps' progress)
            self._setup_canon(canon_progress if self.rank == 0 else None)
        self.precision = resolve_precision(cfg.precision, self.device)
        self.memory_format = torch.channels_last if cfg.channels_last else \
            torch.contiguous_format
        self.net.to(memory_format=self.memory_format)
        self.first_pass = None
        if cfg.isolate > 0 and cfg.isolate_source == "init":
            if init is None:
                raise ValueError("isolate_source init: needs an --init checkpoint")
            self.first_pass = copy.deepcopy(self.net).eval().requires_grad_(False)
            # export.mask_prior_offset's calibration, from the masks already loaded
            self.first_offset = float(np.log(max(float(self.train.mask.mean()), 1e-3)))
        elif cfg.isolate_source not in ("mask", "init"):
            raise ValueError(f"isolate_source: expected mask or init, got {cfg.isolate_source!r}")
        if cfg.stage == "depth" and self.net.nocs_decoder is not None:
            # Stage 1 leaves the NOCS branch untouched (and DDP must not wait for it).
            self.net.nocs_decoder.requires_grad_(False)
            self.net.nocs_head.requires_grad_(False)
        self.frozen = ()
        if cfg.nocs_only:
            problem = nocs_only_problem(cfg.stage, cfg.nocs_trains_encoder)
            if problem:
                raise ValueError(f"nocs_only: {problem}")
            # A fine-tune that must not move the masks and depth a model ships with: no
            # gradient, and BatchNorm in eval mode, so that its running statistics stay and
            # the NOCS branch learns on the features inference gives it.
            self.frozen = (self.net.encoder, self.net.trunk, self.net.depth_head,
                           self.net.mask_head)
            for m in self.frozen:
                m.requires_grad_(False)
        self._train_mode()
        self.model = self.net
        if self.world > 1:
            self.model = torch.nn.parallel.DistributedDataParallel(
                self.net, device_ids=[self.device.index] if self.device.type == "cuda" else None)
        self._losses, self._nocs_terms = self.compute_losses, self.nocs_terms
        if cfg.compile:
            self._losses = _compiled(self.compute_losses)
            self._nocs_terms = _compiled(self.nocs_terms)
        nocs_params = {id(p) for m in (self.net.nocs_decoder, self.net.nocs_head)
                       if m is not None for p in m.parameters()}
        # A pretrained encoder may move slower than the decoders learning from scratch.
        enc_params = {id(p) for p in self.net.encoder.parameters()} if cfg.lr_encoder else set()
        groups = [{"params": [p for p in self.net.parameters() if p.requires_grad
                              and id(p) not in nocs_params | enc_params], "base_lr": cfg.lr}]
        if enc_params:
            groups.append({"params": [p for p in self.net.encoder.parameters()
                                      if p.requires_grad], "base_lr": cfg.lr_encoder})
        groups = [g for g in groups if g["params"]]
        if cfg.stage in NOCS_STAGES:
            groups.append({"params": [p for p in self.net.parameters() if id(p) in nocs_params],
                           "base_lr": cfg.lr_nocs})
        # fused: one kernel per parameter instead of a dozen (the same Adam, up to rounding).
        self.opt = torch.optim.Adam([{**g, "lr": g["base_lr"]} for g in groups],
                                    fused=cfg.fused_adam)
        self.vgg = None
        if cfg.w_perceptual > 0 or (cfg.stage == "nocs" and cfg.w_nocs_perceptual > 0):
            self.vgg = losses.VGG16Features(seed=cfg.seed).to(self.device)
            if cfg.vgg_weights:
                self.vgg.load_torchvision(cfg.vgg_weights)
        if len(self.trips) < self.world:
            raise DatasetError(f"{cfg.data}: {len(self.trips)} train triplets for "
                               f"{self.world} processes; each needs at least one")
        self.steps_per_epoch = len(rank_batches(np.arange(len(self.trips)), 0, self.world,
                                                cfg.batch_size))
        self.total_steps = cfg.epochs * self.steps_per_epoch
        if cfg.max_steps:
            self.total_steps = min(self.total_steps, cfg.max_steps)
        self.step = 0
        self.gen = torch.Generator().manual_seed(self._order_seed + 1000 * self.rank)
        if self.rank == 0:
            self.out.mkdir(parents=True, exist_ok=True)
            config = {"train": cfg.to_dict(), "net": self.net.cfg.to_dict(),
                      "dataset": {"root": str(info.root), "category": info.category,
                                  "image_size": [info.width, info.height],
                                  "train_instances": len(info.split("train")),
                                  "train_triplets": int(len(self.trips))},
                      "runtime": {"precision": self.precision, "device": str(self.device),
                                  "threads": torch.get_num_threads(),
                                  "world_size": self.world}}
            files.write_json(self.out / "config.json", config, sort_keys=False)
        if resume:
            self.load(self.out / "checkpoint.pt")

    # -------------------------------------------------------------- setup
    def _nocs_branch_state(self) -> dict:
        """Copies of the NOCS decoder's and head's parameters (state_dict keys)."""
        return {k: v.clone() for k, v in self.net.state_dict().items()
                if k.startswith(("nocs_decoder.", "nocs_head."))}

    def _setup_distributed(self) -> None:
        if int(os.environ.get("WORLD_SIZE", "1")) > 1 and not dist.is_initialized():
            backend = "nccl" if torch.cuda.is_available() and self.cfg.device != "cpu" else "gloo"
            dist.init_process_group(backend)

    def _device(self) -> torch.device:
        want = self.cfg.device
        if want == "auto":
            want = "cuda" if torch.cuda.is_available() else "cpu"
        if want == "cuda":
            local = int(os.environ.get("LOCAL_RANK", "0"))
            torch.cuda.set_device(local)
            return torch.device("cuda", local)
        return torch.device("cpu")

    def _setup_canon(self, progress=None) -> None:
        """T_cano for every training view, from C3DPO and the initial network's depth."""
        from . import c3dpo
        from .tcano import CanonResult, compute, predict_depth

        if not self.cfg.init or not self.cfg.c3dpo:
            raise ValueError("stage nocs needs --init (a stage-1 checkpoint) and --c3dpo")
        cache = self.out / "canon.npz"
        names = self.info.split("train")
        key = json.dumps([self.cfg.data, self.cfg.init, self.cfg.c3dpo, self.cfg.canon_mode])
        if cache.is_file() and str(np.load(cache)["key"]) == key:
            # Same init, C3DPO and mode (a resume, or a rerun): the same T_cano.
            z = np.load(cache)
            res = CanonResult(z["M"], z["valid"], z["instance"], z["view"],
                              json.loads(str(z["stats"])))
        else:
            model, _ = c3dpo.load(self.cfg.c3dpo)
            res = compute(self.info, names, model,
                          lambda d: predict_depth(self.net, d.rgb, self.device)
                          * (d.K[0, 0] / self.f_ref if self.f_ref else 1.0),
                          self.cfg.canon_mode, progress=progress)
        if not (np.array_equal(res.instance, self.train.instance)
                and np.array_equal(res.view, self.train.view)):
            raise RuntimeError("T_cano views do not line up with the training views")
        self.M = torch.from_numpy(np.nan_to_num(res.M)).float().to(self.device)
        self.M_valid = torch.from_numpy(res.valid).float().to(self.device)
        if self.rank == 0:
            self.out.mkdir(parents=True, exist_ok=True)
            files.write_json(self.out / "canon.json", res.stats, sort_keys=False)
            buf = io.BytesIO()
            np.savez(buf, M=res.M, valid=res.valid, instance=res.instance, view=res.view,
                     stats=json.dumps(res.stats), key=key)
            files.atomic_write_bytes(self.out / "canon.npz", buf.getvalue())

    def _train_mode(self) -> None:
        self.net.train()
        for m in self.frozen:
            m.eval()

    def lr_factor(self, step: int) -> float:
        frac = step / max(self.total_steps, 1)
        return 0.1 ** sum(frac >= f for f in self.cfg.decay_at)

    def focal_ratio(self, K: torch.Tensor) -> torch.Tensor:
        """(B, 1, 1, 1) fx / fx_ref for intrinsics K (B, 3, 3): reference depth -> view depth."""
        if not self.f_ref:
            return torch.ones(K.shape[0], 1, 1, 1, device=K.device)
        return (K[:, 0, 0] / self.f_ref).view(-1, 1, 1, 1)

    # -------------------------------------------------------------- one step
    def process_batch(self, batch: dict) -> dict[str, torch.Tensor]:
        nocs = self.cfg.stage in NOCS_STAGES
        with self.autocast():
            out = self.model(batch.get("input", batch["image"]), with_nocs=nocs,
                             nocs_trains_encoder=nocs and self.cfg.nocs_trains_encoder)
        out = {**out, "depth": out["depth"] * self.focal_ratio(batch["K"])}
        terms = self._losses(batch, out)
        if self.cfg.stage == "supervised":
            extra = self.supervised_terms(batch, out)
            terms["total"] = terms["total"] + extra.pop("total")
            terms.update(extra)
        elif nocs:
            extra = self._nocs_terms(batch, out, self.neighbour_nocs(batch))
            terms["total"] = terms["total"] + extra.pop("total")
            terms.update(extra)
        return terms

    def nocs_losses(self, batch: dict, out: dict) -> dict[str, torch.Tensor]:
        """L_nocs: L_geo + L_ph (+ L_per) against N_depth + L_smooth, on the NOCS branch."""
        return self.nocs_terms(batch, out, self.neighbour_nocs(batch))

    def neighbour_nocs(self, batch: dict) -> list[torch.Tensor]:
        """The neighbours' NOCS (targets of L_geo, as the depth is: no gradient)."""
        with torch.no_grad(), self.autocast():
            # One forward per neighbour as before (BatchNorm's batch statistics), without
            # the depth/mask decoder, whose outputs were never used here.
            return [self.net(batch["sources"][:, k], with_depth=False)["nocs"]
                    for k in range(batch["sources"].shape[1])]

    def nocs_terms(self, batch: dict, out: dict, src: list[torch.Tensor]
                   ) -> dict[str, torch.Tensor]:
        """The terms of L_nocs given the neighbours' NOCS src (no network in here)."""
        cfg = self.cfg
        nocs, image, depth = out["nocs"], batch["image"], out["depth"].detach()
        idx = batch["index"]
        valid_view = self.M_valid[idx].view(-1, 1, 1, 1)
        mask = batch["mask"] * valid_view
        target = warp.n_depth(depth, batch["K"], self.M[idx])
        warped, valid = zip(*(warp.inverse_warp(n, depth, batch["K"], batch["T_src_tgt"][:, k])
                              for k, n in enumerate(src)))
        geo = losses.geometric(nocs, list(warped), list(valid), mask)
        ph = losses.photometric(nocs, target, mask)
        smooth = losses.smoothness(nocs, image, batch["mask"])
        total = cfg.w_geo * geo + cfg.w_nocs_photometric * ph + cfg.w_nocs_smooth * smooth
        res = {"nocs_geo": geo, "nocs_photometric": ph, "nocs_smooth": smooth}
        if cfg.w_nocs_perceptual > 0:
            per = losses.perceptual(self.vgg, nocs, target, mask)
            total = total + cfg.w_nocs_perceptual * per
            res["nocs_perceptual"] = per
        res["total"] = total
        return res

    def supervised_terms(self, batch: dict, out: dict) -> dict[str, torch.Tensor]:
        """The baseline's NOCS loss: L1 to the ground-truth NOCS inside the GT mask."""
        l1 = losses.masked_mean((out["nocs"].float() - batch["nocs_gt"]).abs(), batch["mask"])
        return {"nocs_l1": l1, "total": l1}

    def autocast(self):
        """bfloat16 autocast of the network's forward (precision bf16), else nothing."""
        if self.precision == "bf16":
            return torch.autocast(self.device.type, dtype=torch.bfloat16)
        return nullcontext()

    def make_batch(self, trip: np.ndarray) -> dict[str, torch.Tensor]:
        """The training batch of triplets trip (B, 3), colour jittered from self.gen."""
        batch = make_batch(self.train, trip, self.device, self.gen, self.cfg.jitter,
                           memory_format=self.memory_format)
        batch["index"] = torch.from_numpy(trip[:, 0]).to(self.device)
        if self.cfg.isolate > 0:
            keep, joined = batch["mask"], self.cfg.isolate_joined
            if self.first_pass is not None:
                keep, joined = self.first_foreground(batch["image"]), 0.0
            batch["input"] = isolation_inputs(batch["image"], keep, self.gen, self.cfg.isolate,
                                              self.cfg.isolate_spread, joined)
        if self.train.nocs is not None:     # the supervised baseline's target
            batch["nocs_gt"] = torch.from_numpy(self.train.nocs[trip[:, 0]].astype(
                np.float32)).permute(0, 3, 1, 2).to(self.device)
        return batch

    @torch.no_grad()
    def first_foreground(self, image: torch.Tensor) -> torch.Tensor:
        """(B, 1, H, W) {0, 1}: the frozen --init network's calibrated foreground of image
        (B, 3, H, W), the first pass an isolating pass would follow."""
        with self.autocast():
            logits = self.first_pass(image, with_nocs=False)["mask_logits"]
        return (logits.float() + self.first_offset > 0).float()

    def train_step(self, batch: dict) -> dict[str, float]:
        """One optimizer step on batch (of make_batch); returns the losses as floats."""
        for g in self.opt.param_groups:
            g["lr"] = g["base_lr"] * self.lr_factor(self.step)
        terms = self.process_batch(batch)
        self.opt.zero_grad(set_to_none=True)
        terms["total"].backward()
        self.opt.step()
        self.step += 1
        return {k: float(v.detach()) for k, v in terms.items()}

    def generate_warped(self, batch: dict, depth: torch.Tensor):
        """The target synthesised from each source: lists of (B, 3, H, W) and valid masks."""
        warped, valid = [], []
        for k in range(batch["sources"].shape[1]):
            w, v = inverse_warp(batch["sources"][:, k], depth, batch["K"],
                                batch["T_src_tgt"][:, k])
            warped.append(w)
            valid.append(v)
        return warped, valid

    def compute_losses(self, batch: dict, out: dict) -> dict[str, torch.Tensor]:
        cfg = self.cfg
        image, mask, depth = batch["image"], batch["mask"], out["depth"]
        warped, valid = self.generate_warped(batch, depth)
        ph = sum(losses.photometric(w, image, mask * v) for w, v in zip(warped, valid)) / len(warped)
        total = cfg.w_photometric * ph
        res = {"photometric": ph}
        if self.vgg is not None and cfg.w_perceptual > 0:
            with torch.no_grad():   # the target's features, once for both neighbours
                feat = self.vgg(image)
            per = sum(losses.perceptual(self.vgg, w, image, mask * v, feat)
                      for w, v in zip(warped, valid)) / len(warped)
            total = total + cfg.w_perceptual * per
            res["perceptual"] = per
        mean_depth = losses.masked_mean(depth, mask).clamp(min=1e-3)
        smooth = losses.smoothness(depth / mean_depth, image, mask)
        bce = losses.mask_bce(out["mask_logits"], mask)
        total = total + cfg.w_smooth * smooth + cfg.w_mask * bce
        res.update(smooth=smooth, mask_bce=bce, total=total)
        return res

    # -------------------------------------------------------------- loops
    def run(self, progress=None) -> dict:
        cfg = self.cfg
        history = []
        epoch = self.step // self.steps_per_epoch
        last = {}
        while self.step < self.total_steps:
            # One permutation per epoch, the same on every rank and after a resume.
            perm = np.random.default_rng([self._order_seed, epoch]).permutation(len(self.trips))
            todo = rank_batches(perm, self.rank, self.world, cfg.batch_size)
            todo = todo[self.step % self.steps_per_epoch:][:self.total_steps - self.step]
            trips = [self.trips[b] for b in todo]
            t0 = t_epoch = time.perf_counter()
            for batch in self._batches(trips):
                last = self.train_step(batch)
                t1 = time.perf_counter()
                last["sec_per_step"], t0 = t1 - t0, t1
                if progress is not None and self.rank == 0:
                    progress(self.step, self.total_steps, last)
                if self.step % cfg.checkpoint_every == 0:
                    self.save()
            epoch += 1
            # The last step's time alone is noisy; the epoch's mean is the rate to quote.
            rate = (time.perf_counter() - t_epoch) / max(len(trips), 1)
            if self.val is not None and self.rank == 0:
                metrics = {"epoch": epoch, "step": self.step, **self.validate(),
                           **{f"train_{k}": v for k, v in last.items()},
                           "epoch_sec_per_step": rate}
                history.append(metrics)
                with open(self.out / "metrics.jsonl", "a") as f:
                    f.write(json.dumps(metrics) + "\n")
        self.save()
        if dist.is_initialized():
            dist.barrier()
        return history[-1] if history else last

    def _batches(self, trips: list[np.ndarray]):
        """make_batch of each triplet set in turn; with prefetch the next one is built in a
        thread while the caller steps (the same batches, in the same order, from the same
        generator: self.gen is only ever used by one batch at a time)."""
        if not self.cfg.prefetch or len(trips) < 2:
            yield from (self.make_batch(t) for t in trips)
            return
        with ThreadPoolExecutor(1, thread_name_prefix="draco-batch") as pool:
            nxt = pool.submit(self.make_batch, trips[0])
            for k in range(len(trips)):
                batch = nxt.result()
                if k + 1 < len(trips):
                    nxt = pool.submit(self.make_batch, trips[k + 1])
                yield batch

    @torch.no_grad()
    def validate(self) -> dict[str, float]:
        """Depth L1 / abs-rel inside the GT mask, mask IoU, photometric error (val split)."""
        self.net.eval()
        v = self.val
        idx = np.flatnonzero(v.view % self.cfg.val_every_view == 0)
        l1, absrel, inter, union, ph = [], [], 0.0, 0.0, []
        nocs_stage = self.cfg.stage in NOCS_STAGES
        frame = FrameFit(np.random.default_rng(0))
        trips = {int(t[0]): t for t in triplets(v)}
        for s in range(0, len(idx), 16):
            ids = idx[s:s + 16]
            img = torch.from_numpy(v.rgb[ids]).permute(0, 3, 1, 2).float().to(self.device) / 255
            out = self.net(img, with_nocs=nocs_stage)
            if nocs_stage:
                pred_n = out["nocs"].permute(0, 2, 3, 1).cpu().numpy()
                for k, i in enumerate(ids):
                    frame.add(pred_n[k], v.mask[i], v.nocs[i], v.mask[i])
            d = (out["depth"] * self.focal_ratio(torch.from_numpy(v.K[ids]).to(self.device))
                 )[:, 0].cpu().numpy()
            m_pred = foreground(out["mask"][:, 0].cpu().numpy())
            for k, i in enumerate(ids):
                gt_m = v.mask[i]
                gt_d = v.depth[i]
                if gt_m.any():
                    e1, e2 = depth_errors(d[k], gt_d, gt_m)
                    l1.append(e1)
                    absrel.append(e2)
                i_n, u_n = mask_overlap(m_pred[k], gt_m)     # pooled over the split
                inter += i_n
                union += u_n
            have = [i for i in ids if int(i) in trips]
            if have:
                batch = make_batch(v, np.array([trips[int(i)] for i in have]), self.device)
                dep = self.net(batch["image"], with_nocs=False)["depth"] \
                    * self.focal_ratio(batch["K"])
                warped, valid = self.generate_warped(batch, dep)
                ph.append(float(sum(losses.photometric(w, batch["image"], batch["mask"] * vv)
                                    for w, vv in zip(warped, valid)) / len(warped)))
        self._train_mode()
        res = {"val_depth_l1": float(np.mean(l1)), "val_depth_absrel": float(np.mean(absrel)),
               "val_mask_iou": float(inter / max(union, 1)),
               "val_photometric": float(np.mean(ph)) if ph else float("nan")}
        if len(frame):
            # NOCS against GT after one similarity for the whole split (frames differ).
            a, b = frame.pairs()
            F = frame.fit()
            res["val_nocs_error_aligned"] = float(np.linalg.norm(F(a) - b, axis=1).mean())
        return res

    # -------------------------------------------------------------- checkpoints
    def save(self) -> None:
        if self.rank != 0:
            return
        # Contiguous float32 tensors whatever channels_last / precision trained them.
        model = {k: v.contiguous() for k, v in self.net.state_dict().items()}
        state = {"model": model, "optimizer": self.opt.state_dict(),
                 "step": self.step, "train": self.cfg.to_dict(), "net": self.net.cfg.to_dict()}
        buf = io.BytesIO()
        torch.save(state, buf)
        files.atomic_write_bytes(self.out / "checkpoint.pt", buf.getvalue())

    def load(self, path: Path) -> None:
        state = torch.load(path, map_location=self.device, weights_only=False)
        self.net.load_state_dict(state["model"])
        self.opt.load_state_dict(state["optimizer"])
        self.step = int(state["step"])
