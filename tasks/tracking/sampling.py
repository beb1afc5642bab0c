"""Adaptive sampling of episode start phases (BeyondMimic's reference-state initialisation).

BeyondMimic (Liao et al., arXiv 2508.08241, Sec. "Adaptive sampling") splits the clip's start times
into S bins of about one second and draws start bins by how often episodes fail there, so that the
hard segments of a long clip get practised instead of the easy ones being oversampled. Written here
from the paper and its public code (HybridRobotics/whole_body_tracking, `commands.py`), which differ
in the statistic; what we do and why:

- Statistic. The paper: "N_s and F_s, the counts of episodes and failures starting in bin s", a
  failure *rate* r_s = F_s / N_s smoothed over time by an exponential moving average. The code
  instead counts failures in the bin where the episode *ended* and takes an EMA of raw counts at
  every control step (not divided by visits), so its scale grows with the number of envs. We keep
  the paper's rate: `update(bins, failed)` takes one bin per finished episode (its start bin, as
  the paper; a timeout is a finished episode that did not fail) and, for each bin seen in the
  batch, r_s <- (1 - α) r_s + α F_s / N_s (α = 0.001). Bins not seen keep their rate.
- Smoothing. A non-causal kernel k_i ∝ λ^i, i = 0..K-1 (λ = 0.8), looks *forward* in time:
  r̃_s = Σ_i k_i r_{s+i} (the last bin repeated past the end, as the code pads), so the bins that
  lead into a hard segment get weight too: a fall is often caused a moment before it shows.
- Probabilities. As the code: p_s ∝ r̃_s + u / S with u = 0.1, normalised. The uniform share keeps
  every bin in play (no forgetting of the easy parts) and gives uniform sampling while nothing
  fails; every bin gets at least (u / S) / (Σ r̃ + u).
- Kernel size. The code's default is K = 1 (no smoothing); we default to K = 3 (weights
  0.41, 0.33, 0.26: the two seconds before a failing bin share in it). Set 1 to match the code.

`mode` gives the ablations: "uniform" (start bins uniform, no adaptation) and "start" (always start
at time 0: no reference-state initialisation). Statistics are kept in every mode.
"""

from __future__ import annotations

import math
from typing import Any

import torch

MODES = ("adaptive", "uniform", "start")


class AdaptiveStartSampler:
    """Failure-weighted start bins over one motion clip, all state in float64 CPU tensors.

    Args:
        num_bins: S, one bin per second of motion (see `bins_for_duration`).
        alpha: EMA rate of the per-bin failure rate, per `update` call that sees the bin.
        uniform_share: u, the uniform mass added before normalising (u / S per bin).
        kernel_lambda: λ, decay of the forward-looking smoothing kernel.
        kernel_size: K, bins the kernel spans (1 turns smoothing off).
        generator: the torch generator every draw uses (pass the env's seeded one).
        mode: "adaptive", "uniform" or "start".
    """

    def __init__(
        self,
        num_bins: int,
        alpha: float = 0.001,
        uniform_share: float = 0.1,
        kernel_lambda: float = 0.8,
        kernel_size: int = 3,
        generator: torch.Generator | None = None,
        mode: str = "adaptive",
    ) -> None:
        if num_bins < 1:
            raise ValueError(f"num_bins must be >= 1, got {num_bins}")
        if not 0.0 < alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {alpha}")
        if uniform_share <= 0.0:
            raise ValueError(f"uniform_share must be > 0 (it keeps every bin reachable), got {uniform_share}")
        if not 0.0 < kernel_lambda <= 1.0:
            raise ValueError(f"kernel_lambda must be in (0, 1], got {kernel_lambda}")
        if kernel_size < 1:
            raise ValueError(f"kernel_size must be >= 1, got {kernel_size}")
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got '{mode}'")
        self.num_bins = num_bins
        self.alpha = alpha
        self.uniform_share = uniform_share
        self.mode = mode
        self.generator = generator
        weights = torch.tensor([kernel_lambda**i for i in range(kernel_size)], dtype=torch.float64)
        self.kernel = weights / weights.sum()
        """(K,) normalised smoothing weights, k_0 for the bin itself, k_i for the bin i ahead."""
        self.failure_rate = torch.zeros(num_bins, dtype=torch.float64)
        """(S,) EMA of the failure rate of episodes attributed to each bin."""
        self.episodes = torch.zeros(num_bins, dtype=torch.float64)
        """(S,) lifetime count of finished episodes per bin (for logging)."""
        self.failures = torch.zeros(num_bins, dtype=torch.float64)
        """(S,) lifetime count of failed episodes per bin (for logging)."""

    @staticmethod
    def bins_for_duration(duration_s: float, bin_s: float = 1.0) -> int:
        """Number of bins of about `bin_s` seconds covering a clip of `duration_s` (at least 1)."""
        return max(1, math.ceil(duration_s / bin_s - 1e-9))

    def bin_of(self, times_s: torch.Tensor, clip_duration_s: float) -> torch.Tensor:
        """Bin index (n,) int64 of times (n,) in [0, clip_duration_s]; bins have equal width."""
        scaled = torch.floor(torch.as_tensor(times_s, dtype=torch.float64) / clip_duration_s * self.num_bins)
        return scaled.clamp(0, self.num_bins - 1).long()

    def update(self, bins: torch.Tensor, failed: torch.Tensor) -> None:
        """Record finished episodes: `bins` (M,) int, the bin each is attributed to (its start bin),
        and `failed` (M,) bool, True if it ended by a termination (False for a timeout)."""
        bins = torch.as_tensor(bins).long().reshape(-1).cpu()
        failed = torch.as_tensor(failed).bool().reshape(-1).cpu()
        if bins.shape != failed.shape:
            raise ValueError(f"bins {tuple(bins.shape)} and failed {tuple(failed.shape)} must match")
        if bins.numel() == 0:
            return
        if int(bins.min()) < 0 or int(bins.max()) >= self.num_bins:
            raise ValueError(f"bin indices must be in [0, {self.num_bins}), got {bins.min()}..{bins.max()}")
        seen = torch.bincount(bins, minlength=self.num_bins).double()
        fails = torch.bincount(bins[failed], minlength=self.num_bins).double()
        hit = seen > 0
        rate = fails[hit] / seen[hit]
        self.failure_rate[hit] = (1.0 - self.alpha) * self.failure_rate[hit] + self.alpha * rate
        self.episodes += seen
        self.failures += fails

    def smoothed_failure_rate(self) -> torch.Tensor:
        """(S,) r̃_s = Σ_i k_i r_{s+i}, the last bin repeated past the clip's end."""
        k = self.kernel.numel()
        padded = torch.cat([self.failure_rate, self.failure_rate[-1:].expand(k - 1)])
        return padded.unfold(0, k, 1) @ self.kernel

    def probabilities(self) -> torch.Tensor:
        """(S,) float64 start-bin probabilities of the current mode; they sum to 1."""
        if self.mode == "uniform":
            return torch.full((self.num_bins,), 1.0 / self.num_bins, dtype=torch.float64)
        if self.mode == "start":
            p = torch.zeros(self.num_bins, dtype=torch.float64)
            p[0] = 1.0
            return p
        weights = self.smoothed_failure_rate() + self.uniform_share / self.num_bins
        return weights / weights.sum()

    def sample(self, n: int) -> torch.Tensor:
        """n start bins (n,) int64, drawn independently from `probabilities` with the generator."""
        if self.mode == "start":
            return torch.zeros(n, dtype=torch.long)
        return torch.multinomial(self.probabilities(), n, replacement=True, generator=self.generator)

    def sample_times(self, n: int, clip_duration_s: float) -> torch.Tensor:
        """n start times (n,) float64 in [0, clip_duration_s): a bin from `sample`, then uniform in it.

        Pass as `clip_duration_s` the span a start may lie in (e.g. (frames - 1) / fps)."""
        if self.mode == "start":
            return torch.zeros(n, dtype=torch.float64)
        bins = self.sample(n)
        offset = torch.rand(n, dtype=torch.float64, generator=self.generator)
        return (bins.double() + offset) * (clip_duration_s / self.num_bins)

    def metrics(self) -> dict[str, float]:
        """Scalars for logging: normalised entropy of the start distribution (1 = uniform), the
        largest bin probability and that bin's position as a fraction of the clip."""
        p = self.probabilities()
        entropy = float(-(p * torch.log(p.clamp(min=1e-300))).sum())
        top_p, top_bin = p.max(0)
        return {
            "sampling_entropy": entropy / math.log(self.num_bins) if self.num_bins > 1 else 1.0,
            "sampling_top1_prob": float(top_p),
            "sampling_top1_bin": float(top_bin) / self.num_bins,
        }

    def state_dict(self) -> dict[str, Any]:
        """The failure statistics (the generator's state is the caller's to checkpoint)."""
        return {
            "num_bins": self.num_bins,
            "failure_rate": self.failure_rate.clone(),
            "episodes": self.episodes.clone(),
            "failures": self.failures.clone(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore `state_dict`'s statistics; the clip must have the same number of bins."""
        if int(state["num_bins"]) != self.num_bins:
            raise ValueError(
                f"sampler state has {state['num_bins']} bins, this sampler {self.num_bins}: another clip?"
            )
        for key in ("failure_rate", "episodes", "failures"):
            value = torch.as_tensor(state[key], dtype=torch.float64).reshape(-1)
            if value.numel() != self.num_bins:
                raise ValueError(
                    f"sampler state '{key}' has {value.numel()} entries, expected {self.num_bins}"
                )
            setattr(self, key, value.clone())


class LibraryStartSampler(AdaptiveStartSampler):
    """`AdaptiveStartSampler` over a library of clips: each clip gets its own bins of about `bin_s`
    seconds, laid end to end in one distribution, so a start (clip and phase together) is drawn by
    how often episodes fail there (BeyondMimic's adaptive sampling, across clips). With nothing
    failing, starts are uniform in time over the whole library: a clip is drawn by its length.

    The forward smoothing kernel stays inside each clip (a failure at a clip's start does not make
    the previous clip's end look hard); "start" mode draws the clip uniformly, from its first frame.
    Bins are numbered clip by clip; `update` takes these global bin numbers.
    """

    def __init__(self, spans_s: list[float], bin_s: float = 1.0, **kwargs: Any) -> None:
        if not spans_s:
            raise ValueError("a library sampler needs at least one clip")
        self.clip_bins = torch.tensor([self.bins_for_duration(s, bin_s) for s in spans_s])
        """(C,) bins of each clip."""
        super().__init__(int(self.clip_bins.sum()), **kwargs)
        self.spans_s = torch.tensor(spans_s, dtype=torch.float64)
        """(C,) the span each clip's starts may lie in, seconds."""
        self.first_bin = torch.cumsum(self.clip_bins, 0) - self.clip_bins
        """(C,) each clip's first global bin."""
        self.bin_clip = torch.repeat_interleave(torch.arange(len(spans_s)), self.clip_bins)
        """(S,) the clip each global bin belongs to."""

    def smoothed_failure_rate(self) -> torch.Tensor:
        k = self.kernel.numel()
        parts = []
        for first, count in zip(self.first_bin.tolist(), self.clip_bins.tolist(), strict=True):
            rate = self.failure_rate[first : first + count]
            padded = torch.cat([rate, rate[-1:].expand(k - 1)])
            parts.append(padded.unfold(0, k, 1) @ self.kernel)
        return torch.cat(parts)

    def sample_starts(self, n: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """n starts: (clip (n,) int64, time in that clip (n,) float64 s, global bin (n,) int64)."""
        if self.mode == "start":
            clips = torch.randint(len(self.spans_s), (n,), generator=self.generator)
            return clips, torch.zeros(n, dtype=torch.float64), self.first_bin[clips]
        bins = self.sample(n)
        clips = self.bin_clip[bins]
        width = self.spans_s[clips] / self.clip_bins[clips].double()
        offset = torch.rand(n, dtype=torch.float64, generator=self.generator)
        return clips, ((bins - self.first_bin[clips]).double() + offset) * width, bins
