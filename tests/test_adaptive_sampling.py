"""The adaptive start sampler (tasks/tracking/sampling.py) on synthetic failure statistics."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch

from tasks.tracking.sampling import AdaptiveStartSampler

S = 20  # bins: a 20 s clip


def sampler(seed: int = 0, **kwargs) -> AdaptiveStartSampler:
    return AdaptiveStartSampler(S, generator=torch.Generator().manual_seed(seed), **kwargs)


def fail_only_in(s: AdaptiveStartSampler, bad_bin: int, rounds: int = 200) -> None:
    """Every bin finishes 4 episodes per round; all of `bad_bin`'s fail, none elsewhere."""
    bins = torch.arange(s.num_bins).repeat(4)
    for _ in range(rounds):
        s.update(bins, bins == bad_bin)


def test_failures_in_bin_7_put_the_mass_on_bin_7_and_the_bins_before_it():
    s = sampler(alpha=0.05)
    fail_only_in(s, 7)
    p = s.probabilities()
    rate = 1.0 - 0.95**200  # the EMA after 200 rounds of rate 1 from 0
    assert s.failure_rate[7].item() == pytest.approx(rate)
    assert s.failure_rate.sum().item() == pytest.approx(rate)
    # Kernel 0.8^i, K = 3, normalised: 1, 0.8, 0.64 over 2.44; it looks forward, so bins 7, 6, 5 share.
    k = np.array([1.0, 0.8, 0.64]) / 2.44
    total = rate + 0.1
    floor = 0.1 / S / total
    assert int(p.argmax()) == 7
    assert p[7].item() == pytest.approx((k[0] * rate + 0.1 / S) / total)
    assert p[6].item() == pytest.approx((k[1] * rate + 0.1 / S) / total)
    assert p[5].item() == pytest.approx((k[2] * rate + 0.1 / S) / total)
    assert p[7] > p[6] > p[5] > p[4]
    # Bins after the failure, and more than K - 1 before it, get only the uniform share.
    for b in [*range(0, 5), *range(8, S)]:
        assert p[b].item() == pytest.approx(floor)


def test_kernel_size_one_is_the_reference_codes_default_no_smoothing():
    s = sampler(alpha=0.05, kernel_size=1)
    fail_only_in(s, 7)
    p = s.probabilities()
    assert p[6].item() == pytest.approx(p[8].item())
    assert p[7] > 10 * p[6]


def test_the_last_bin_smooths_against_itself():
    s = sampler(alpha=0.05)
    fail_only_in(s, S - 1)
    smoothed = s.smoothed_failure_rate()
    assert smoothed[-1].item() == pytest.approx(s.failure_rate[-1].item())  # padding repeats the last bin
    assert int(s.probabilities().argmax()) == S - 1


def test_uniform_floor_and_normalisation_on_random_statistics():
    g = torch.Generator().manual_seed(3)
    for trial in range(5):
        s = sampler(alpha=0.3)
        for _ in range(30):
            bins = torch.randint(0, S, (64,), generator=g)
            s.update(bins, torch.rand(64, generator=g) < bins.double() / S)  # later bins fail more
        p = s.probabilities()
        assert p.dtype == torch.float64
        assert p.sum().item() == pytest.approx(1.0, abs=1e-12)
        total = s.smoothed_failure_rate().sum().item() + 0.1
        assert p.min().item() >= 0.1 / S / total - 1e-15, trial
    for mode in ("uniform", "start"):
        p = sampler(mode=mode).probabilities()
        assert p.sum().item() == pytest.approx(1.0)
    np.testing.assert_allclose(sampler(mode="uniform").probabilities().numpy(), np.full(S, 1 / S))


def test_no_failures_means_uniform_sampling():
    s = sampler()
    s.update(torch.arange(S), torch.zeros(S, dtype=torch.bool))
    np.testing.assert_allclose(s.probabilities().numpy(), np.full(S, 1 / S))


def test_ema_update_by_hand():
    s = sampler(alpha=0.1)
    # Bin 3: 4 episodes, 1 failed (the others timed out) -> rate 0.25; EMA 0.1 * 0.25 = 0.025.
    s.update(torch.tensor([3, 3, 3, 3, 5]), torch.tensor([True, False, False, False, False]))
    assert s.failure_rate[3].item() == pytest.approx(0.025)
    assert s.failure_rate[5].item() == 0.0
    # Bin 3 again: 2 episodes, both failed -> 0.9 * 0.025 + 0.1 * 1 = 0.1225; unseen bin 5 keeps 0.
    s.update(torch.tensor([3, 3]), torch.tensor([True, True]))
    assert s.failure_rate[3].item() == pytest.approx(0.1225)
    assert s.episodes[3].item() == 6 and s.failures[3].item() == 3 and s.episodes[5].item() == 1
    s.update(torch.tensor([], dtype=torch.long), torch.tensor([], dtype=torch.bool))  # nothing finished
    assert s.failure_rate[3].item() == pytest.approx(0.1225)
    with pytest.raises(ValueError):
        s.update(torch.tensor([S]), torch.tensor([True]))


def test_seeded_draws_repeat_and_follow_the_probabilities():
    a, b = sampler(seed=11, alpha=0.05), sampler(seed=11, alpha=0.05)
    fail_only_in(a, 12)
    fail_only_in(b, 12)
    assert torch.equal(a.sample(500), b.sample(500))
    assert torch.equal(a.sample_times(500, 20.0), b.sample_times(500, 20.0))
    c = sampler(seed=12, alpha=0.05)
    fail_only_in(c, 12)
    assert not torch.equal(a.sample(500), c.sample(500))
    counts = torch.bincount(a.sample(40_000), minlength=S).double() / 40_000
    np.testing.assert_allclose(counts.numpy(), a.probabilities().numpy(), atol=0.01)


def test_sample_times_fall_in_their_bins():
    s = sampler(seed=5, alpha=0.05)
    fail_only_in(s, 4)
    duration = 13.7  # bins need not be exactly 1 s
    gen_state = s.generator.get_state()
    bins = s.sample(1000)
    s.generator.set_state(gen_state)
    times = s.sample_times(1000, duration)
    assert times.dtype == torch.float64
    assert times.min() >= 0.0 and times.max() < duration
    assert torch.equal(s.bin_of(times, duration), bins)
    assert AdaptiveStartSampler.bins_for_duration(13.7) == 14
    assert AdaptiveStartSampler.bins_for_duration(10.0) == 10
    assert AdaptiveStartSampler.bins_for_duration(0.2) == 1


def test_no_rsi_mode_always_starts_at_zero():
    s = sampler(mode="start")
    fail_only_in(s, 7, rounds=5)  # statistics are still kept
    assert s.failures[7].item() == 20
    assert torch.equal(s.sample_times(10, 20.0), torch.zeros(10, dtype=torch.float64))
    assert torch.equal(s.sample(10), torch.zeros(10, dtype=torch.long))


def test_state_dict_round_trip_through_a_checkpoint():
    s = sampler(seed=2, alpha=0.05)
    fail_only_in(s, 9, rounds=50)
    buffer = io.BytesIO()
    torch.save({"sampler": s.state_dict()}, buffer)
    buffer.seek(0)
    state = torch.load(buffer, weights_only=True)["sampler"]
    restored = sampler(seed=2, alpha=0.05)
    restored.load_state_dict(state)
    assert torch.equal(restored.failure_rate, s.failure_rate)
    assert torch.equal(restored.episodes, s.episodes) and torch.equal(restored.failures, s.failures)
    assert torch.equal(restored.probabilities(), s.probabilities())
    s.generator.manual_seed(4)
    restored.generator.manual_seed(4)
    assert torch.equal(restored.sample(100), s.sample(100))
    # The state is a copy: training on does not change what was saved.
    saved = s.state_dict()
    s.update(torch.tensor([0]), torch.tensor([True]))
    assert saved["failure_rate"][0].item() == 0.0 and s.failure_rate[0].item() > 0.0
    with pytest.raises(ValueError, match="bins"):
        AdaptiveStartSampler(S + 1).load_state_dict(state)


def test_bad_arguments():
    for kwargs in (
        {"num_bins": 0},
        {"alpha": 0.0},
        {"uniform_share": 0.0},
        {"kernel_size": 0},
        {"mode": "x"},
    ):
        with pytest.raises(ValueError):
            AdaptiveStartSampler(**{"num_bins": S, **kwargs})
