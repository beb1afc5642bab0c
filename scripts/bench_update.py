"""The PPO update's cost alone, on synthetic data: an MLP actor and critic (ELU, Adam, gradient
clipping), 5 epochs x 4 minibatches over one iteration's batch, as rsl-rl's update runs them.

    python scripts/bench_update.py [--threads 2] [--hidden 128 128 128] [--bf16] [--compile]
        [--samples 24576] [--obs 45 56] [--actions 12]

Prints seconds per update (mean of 3 after one warm-up). For comparing variants on one machine in
one session: the figures in docs/benchmarks.md (issue 22) came from runs of it one after another.
"""

from __future__ import annotations

import argparse
import time

import torch
from torch import nn


def mlp(inputs: int, outputs: int, hidden: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(inputs, width), nn.ELU()]
        inputs = width
    return nn.Sequential(*layers, nn.Linear(inputs, outputs))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--hidden", type=int, nargs="+", default=[128, 128, 128])
    parser.add_argument("--bf16", action="store_true", help="bfloat16 autocast (rsl-rl's mixed precision)")
    parser.add_argument("--compile", action="store_true", help="torch.compile the actor and critic")
    parser.add_argument("--samples", type=int, default=1024 * 24)
    parser.add_argument("--obs", type=int, nargs=2, default=[45, 56], help="actor and critic inputs")
    parser.add_argument("--actions", type=int, default=12)
    parser.add_argument("--epochs", type=int, default=5)
    parser.add_argument("--minibatches", type=int, default=4)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    actor = mlp(args.obs[0], args.actions, args.hidden)
    critic = mlp(args.obs[1], 1, args.hidden)
    params = [*actor.parameters(), *critic.parameters()]
    optimizer = torch.optim.Adam(params, lr=1e-3)
    if args.compile:
        actor, critic = torch.compile(actor), torch.compile(critic)
    n = args.samples
    obs, critic_obs = torch.randn(n, args.obs[0]), torch.randn(n, args.obs[1])
    actions, returns = torch.randn(n, args.actions), torch.randn(n, 1)

    def update() -> None:
        for _ in range(args.epochs):
            for batch in torch.randperm(n).chunk(args.minibatches):
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=args.bf16):
                    loss = (actor(obs[batch]) - actions[batch]).square().mean()
                    loss = loss + (critic(critic_obs[batch]) - returns[batch]).square().mean()
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(params, 1.0)
                optimizer.step()

    update()
    start = time.perf_counter()
    for _ in range(3):
        update()
    seconds = (time.perf_counter() - start) / 3
    flags = " bf16" if args.bf16 else ""
    flags += " compiled" if args.compile else ""
    print(f"threads {args.threads} hidden {args.hidden}{flags}: {seconds:.3f} s per update")


if __name__ == "__main__":
    main()
