"""Data-parallel training on CPUs: one process (rank) per slice of envs, gradients averaged over gloo.

Every rank steps its own `num_envs` envs on the native backend, seeded `seed + rank`; rank 0's model
is broadcast at the start and PPO all-reduces gradients (rsl-rl-lib's multi-GPU path, pointed at
gloo instead of NCCL). Rank 0 alone writes the run folder, and its logged throughput counts every
rank: one iteration collects `world_size * num_envs * num_steps_per_env` samples.

Launch with torchrun (`python -m torch.distributed.run` is the same). One machine, 4 ranks:

    torchrun --nproc_per_node=4 -m legged_rl.cli train num_envs=128 max_iterations=150

Two machines, 8 ranks each; run on both, changing only `--node_rank` (`--master_addr` is node 0's
address, reachable from node 1; set GLOO_SOCKET_IFNAME=<interface> if gloo picks the wrong one):

    torchrun --nnodes=2 --node_rank=0 --nproc_per_node=8 --master_addr=10.0.0.1 --master_port=29500 \
        -m legged_rl.cli train num_envs=128 run_dir=runs/dp
    torchrun --nnodes=2 --node_rank=1 --nproc_per_node=8 --master_addr=10.0.0.1 --master_port=29500 \
        -m legged_rl.cli train num_envs=128 run_dir=runs/dp

The run folder is written on node 0. `resume=true` reads the checkpoint on every rank, so resuming
over several machines needs the run folder on a filesystem they share.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch.distributed as dist


@dataclass(frozen=True)
class DistInfo:
    """Where this process sits in the job, from torchrun's environment (a lone process: rank 0 of 1)."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    local_world_size: int = 1
    """Ranks on this machine; they share its cores."""

    @property
    def enabled(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def from_env() -> DistInfo:
    env = os.environ
    return DistInfo(
        rank=int(env.get("RANK", "0")),
        world_size=int(env.get("WORLD_SIZE", "1")),
        local_rank=int(env.get("LOCAL_RANK", "0")),
        local_world_size=int(env.get("LOCAL_WORLD_SIZE", "1")),
    )


def init() -> DistInfo:
    """Join the gloo process group when launched with several ranks; safe to call more than once."""
    info = from_env()
    if info.enabled and not dist.is_initialized():
        # The default env:// rendezvous reads MASTER_ADDR and MASTER_PORT, which torchrun sets.
        dist.init_process_group("gloo", rank=info.rank, world_size=info.world_size)
    return info


def destroy() -> None:
    if dist.is_initialized():
        dist.destroy_process_group()


def threads_per_rank(info: DistInfo) -> int:
    """This machine's cores split evenly over its ranks, so they do not oversubscribe them."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1
    return max(1, cores // info.local_world_size)
