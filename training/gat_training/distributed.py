"""Training on several processes with PyTorch's own engine: torchrun starts one process per rank
and sets RANK, WORLD_SIZE, LOCAL_RANK and the rendezvous; each rank joins the process group (NCCL
on GPUs, gloo on CPUs), wraps the model in DistributedDataParallel, and trains on its share of
every global batch. Without torchrun (WORLD_SIZE unset or 1) nothing of this is used.

    torchrun --nproc_per_node 2 -m gat_training train --config ... --threads 1

Every rank draws the same global batch and its augmentation from the same seeded generator and
keeps its rows of it, so the ranks together see exactly what one process sees at the same global
batch; DDP averages the gradients, and the Dice term sums its statistics over the ranks
(``Ranks.sum``), so it is the global batch's. What differs: the depth injector's BatchNorm
statistics are each rank's share's (SyncBatchNorm runs on GPUs only, and is used there)."""
from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class Ranks:
    """This process's place among the training processes."""

    rank: int = 0
    world: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")

    @property
    def main(self) -> bool:
        """The rank that logs, validates and writes checkpoints."""
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world > 1

    def share(self, global_batch: int) -> int:
        """This rank's rows of a global batch: the same number on every rank."""
        if global_batch % self.world:
            raise ValueError(f"batch_size {global_batch} does not split over {self.world} processes: "
                             f"make it a multiple of {self.world}")
        return global_batch // self.world

    def rows(self, t: torch.Tensor) -> torch.Tensor:
        """This rank's rows of a global batch tensor, on its device."""
        n = self.share(t.shape[0])
        return t[self.rank * n:(self.rank + 1) * n].to(self.device)

    def sum(self, t: torch.Tensor) -> torch.Tensor:
        """`t` summed over the ranks, differentiably: the backward pass sums the gradients back,
        so that DDP's average of them is the gradient of the global batch's value."""
        if not self.distributed:
            return t
        from torch.distributed.nn.functional import all_reduce

        return all_reduce(t)

    def mean(self, value: float) -> float:
        """The mean of a number over the ranks (every rank calls it)."""
        if not self.distributed:
            return value
        t = torch.tensor([value], dtype=torch.float64, device=self.device)
        dist.all_reduce(t)
        return float(t) / self.world

    def from_main(self, value: float) -> float:
        """The main rank's number, on every rank: decisions that must agree (a time budget)."""
        if not self.distributed:
            return value
        t = torch.tensor([value], dtype=torch.float64, device=self.device)
        dist.broadcast(t, 0)
        return float(t)


def join() -> Ranks:
    """This process's ranks from torchrun's environment, joining the process group when there are
    several; a single process otherwise."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    cuda = torch.cuda.is_available()
    device = torch.device(f"cuda:{local_rank}") if cuda else torch.device("cpu")
    if cuda:
        torch.cuda.set_device(device)
    if world > 1 and not dist.is_initialized():
        dist.init_process_group(backend="nccl" if cuda else "gloo")
    return Ranks(rank=rank, world=world, local_rank=local_rank, device=device)


def leave(ranks: Ranks) -> None:
    if ranks.distributed and dist.is_initialized():
        dist.destroy_process_group()


def wrap(model: torch.nn.Module, ranks: Ranks) -> torch.nn.Module:
    """The model on this rank's device; in DistributedDataParallel when there are several ranks
    (with synchronised BatchNorm on GPUs)."""
    model = model.to(ranks.device)
    if not ranks.distributed:
        return model
    if ranks.device.type == "cuda":
        model = torch.nn.SyncBatchNorm.convert_sync_batchnorm(model)
    ids = [ranks.local_rank] if ranks.device.type == "cuda" else None
    return torch.nn.parallel.DistributedDataParallel(model, device_ids=ids)
