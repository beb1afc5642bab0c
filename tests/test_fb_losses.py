"""FB / FB-CPR loss terms against hand-computed numbers on tiny tensors."""

from __future__ import annotations

import math

import pytest
import torch

from legged_rl.algos.fb.losses import (
    actor_q,
    discriminator_loss,
    fb_loss,
    gradient_penalty,
    interpolate,
    orthonormality_loss,
    pessimism,
    td_critic_loss,
)
from legged_rl.algos.fb.networks import ObsNormalizer, project_to_sphere, truncated_normal


def test_fb_loss_2x2_by_hand():
    m = torch.tensor([[1.0, 2.0], [3.0, 4.0]])
    m_target = torch.tensor([[0.5, 1.0], [1.5, -1.0]])
    gamma = 0.5
    # Row 1 is terminated: its target term is masked out.
    terms = fb_loss(m, m_target, gamma, not_done=torch.tensor([1.0, 0.0]))
    d00, d01 = 1.0 - 0.5 * 0.5, 2.0 - 0.5 * 1.0  # 0.75, 1.5
    d10, d11 = 3.0, 4.0
    offdiag = 0.5 * (d01**2 + d10**2) / 2  # 2.8125
    diag = -(d00 + d11) / 2  # -2.375
    assert terms.offdiag.item() == pytest.approx(offdiag, abs=1e-6)
    assert terms.diag.item() == pytest.approx(diag, abs=1e-6)
    assert terms.total.item() == pytest.approx(offdiag + diag, abs=1e-6)
    assert terms.total.item() == pytest.approx(0.4375, abs=1e-6)


def test_fb_loss_3x3_ensemble_sums_members():
    m1 = [[0.2, -1.0, 0.5], [1.5, 0.3, -0.4], [0.0, 2.0, 1.0]]
    m2 = [[1.0, 0.0, -0.5], [0.25, -2.0, 0.5], [1.0, 1.0, 3.0]]
    mbar = [[0.4, 0.1, -0.2], [0.3, 0.6, 0.0], [-1.0, 0.5, 0.8]]
    not_done, gamma = [1.0, 1.0, 0.0], 0.9
    expected = 0.0
    for m in (m1, m2):
        diff = [[m[i][j] - gamma * not_done[i] * mbar[i][j] for j in range(3)] for i in range(3)]
        off = [diff[i][j] ** 2 for i in range(3) for j in range(3) if i != j]
        expected += 0.5 * sum(off) / 6 - (diff[0][0] + diff[1][1] + diff[2][2]) / 3
    terms = fb_loss(torch.tensor([m1, m2]), torch.tensor(mbar), gamma, torch.tensor(not_done))
    assert terms.total.item() == pytest.approx(expected, abs=1e-6)


def test_fb_loss_gradient_ignores_target_on_the_diagonal():
    """-mean_diag(M - gamma Mbar) and Touati & Ollivier's -mean_diag(M) give the same gradient."""
    m = torch.randn(4, 4, requires_grad=True)
    m_target, not_done = torch.randn(4, 4), torch.ones(4)
    fb_loss(m, m_target, 0.98, not_done).total.backward()
    ours = m.grad.clone()
    m.grad = None
    off = ~torch.eye(4, dtype=torch.bool)
    reference = 0.5 * (m - 0.98 * m_target)[off].pow(2).mean() - m.diagonal().mean()
    reference.backward()
    torch.testing.assert_close(ours, m.grad)


def test_orthonormality_loss_by_hand():
    b = torch.tensor([[1.0, 1.0], [1.0, -1.0], [1.0, 0.0]])
    # Cov = [[2, 0, 1], [0, 2, 1], [1, 1, 1]]: off-diagonal squares 0, 1, 0, 1, 1, 1; diagonal 2, 2, 1.
    expected = 0.5 * (0 + 1 + 0 + 1 + 1 + 1) / 6 - (2 + 2 + 1) / 3
    assert orthonormality_loss(b).item() == pytest.approx(expected, abs=1e-6)


def test_orthonormality_loss_at_orthonormal_rows():
    q, _ = torch.linalg.qr(torch.randn(5, 5, generator=torch.Generator().manual_seed(0)))
    x = q[:3].clone().requires_grad_(True)  # 3 orthonormal rows in R^5 (n <= d)
    b = x / x.norm(dim=-1, keepdim=True)  # norm-preserving, as B's own normalisation
    loss = orthonormality_loss(b)
    loss.backward()
    assert loss.item() == pytest.approx(-1.0, abs=1e-6)
    assert x.grad.abs().max().item() < 1e-6
    # Without a norm constraint the diagonal term pushes norms up: d/db_i = -2 b_i / n.
    raw = q[:3].clone().requires_grad_(True)
    orthonormality_loss(raw).backward()
    torch.testing.assert_close(raw.grad, -2.0 * q[:3] / 3, atol=1e-6, rtol=0)


def test_pessimism_formulas():
    q = torch.tensor([[1.0, 2.0, 3.0], [3.0, 2.0, 0.0]])
    # mean [2, 2, 1.5]; |Q1 - Q2| / 2 = [1, 0, 1.5]
    assert pessimism(q, "mean_std", 0.5).tolist() == pytest.approx([2 - 0.5, 2 - 0.0, 1.5 - 0.75])
    assert pessimism(q, "mean_std", 0.0).tolist() == pytest.approx([2.0, 2.0, 1.5])
    assert pessimism(q, "min").tolist() == [1.0, 2.0, 0.0]
    assert pessimism(q, "mean").tolist() == pytest.approx([2.0, 2.0, 1.5])
    three = torch.tensor([[0.0], [3.0], [6.0]])  # population std sqrt(6)
    assert pessimism(three, "mean_std", 1.0).item() == pytest.approx(3.0 - math.sqrt(6.0), abs=1e-6)
    with pytest.raises(ValueError):
        pessimism(q, "max")


def test_pessimism_gradient_finite_where_members_agree():
    q = torch.tensor([[1.0], [1.0]], requires_grad=True)
    pessimism(q, "mean_std", 0.5).sum().backward()
    assert torch.isfinite(q.grad).all()


def test_actor_q_is_f_dot_z_then_pessimism():
    f = torch.tensor([[[1.0, 0.0], [0.0, 2.0]], [[3.0, 1.0], [1.0, 1.0]]])  # (E=2, N=2, d=2)
    z = torch.tensor([[1.0, 2.0], [2.0, -1.0]])
    # Q1 = [1*1 + 0*2, 0*2 + 2*-1] = [1, -2]; Q2 = [3 + 2, 2 - 1] = [5, 1]
    assert actor_q(f, z, "mean_std", 0.5).tolist() == pytest.approx([3 - 0.5 * 2, -0.5 - 0.5 * 1.5])
    assert actor_q(f, z, "min").tolist() == pytest.approx([1.0, -2.0])


def test_discriminator_loss_by_hand():
    assert discriminator_loss(torch.zeros(3), torch.zeros(2)).item() == pytest.approx(
        2 * math.log(2), abs=1e-6
    )
    expected = math.log(1 + math.exp(-2.0)) + (math.log(1 + math.exp(-1.0)) + math.log(1 + math.exp(0.5))) / 2
    got = discriminator_loss(torch.tensor([2.0]), torch.tensor([-1.0, 0.5]))
    assert got.item() == pytest.approx(expected, abs=1e-6)


def _linear_logit(weight: torch.Tensor):
    layer = torch.nn.Linear(weight.numel(), 1)
    with torch.no_grad():
        layer.weight.copy_(weight.view(1, -1))
        layer.bias.fill_(0.3)
    return lambda obs, z: layer(torch.cat([obs, z], -1)).squeeze(-1), layer


def test_gradient_penalty_zero_for_a_flat_discriminator():
    logit, _ = _linear_logit(torch.zeros(5))
    obs, z = torch.randn(4, 3), torch.randn(4, 2)
    assert gradient_penalty(logit, obs, z).item() == 0.0


def test_gradient_penalty_of_a_linear_discriminator_is_its_squared_weight_norm():
    w = torch.tensor([1.0, -2.0, 0.5, 3.0, 0.0])
    logit, layer = _linear_logit(w)
    obs, z = torch.randn(4, 3), torch.randn(4, 2)
    penalty = gradient_penalty(logit, obs, z)
    assert penalty.item() == pytest.approx(1 + 4 + 0.25 + 9, abs=1e-5)
    penalty.backward()  # differentiable in the weights: d ||w||^2 / dw = 2 w
    torch.testing.assert_close(layer.weight.grad.view(-1), 2 * w)


def test_interpolate_rows():
    a, b = torch.zeros(2, 2), torch.tensor([[2.0, 4.0], [1.0, 1.0]])
    assert interpolate(a, b, torch.tensor([0.5, 0.0])).tolist() == [[1.0, 2.0], [0.0, 0.0]]


def test_td_critic_loss_by_hand():
    q = torch.tensor([[1.0, 2.0], [0.0, 1.0]])
    reward, next_q, not_done = torch.tensor([0.5, 1.0]), torch.tensor([2.0, 4.0]), torch.tensor([1.0, 0.0])
    # targets: [0.5 + 0.5 * 2, 1 + 0] = [1.5, 1]
    expected = ((1 - 1.5) ** 2 + (2 - 1) ** 2) / 2 + ((0 - 1.5) ** 2 + (1 - 1) ** 2) / 2
    assert td_critic_loss(q, reward, next_q, not_done, 0.5).item() == pytest.approx(expected, abs=1e-6)


def test_truncated_normal_stays_in_bounds_with_straight_through_gradient():
    mean = torch.tensor([[-1.0, 0.0, 0.95, 1.0]]).repeat(1000, 1).requires_grad_(True)
    action = truncated_normal(mean, std=0.2, clip=0.3, generator=torch.Generator().manual_seed(0))
    assert action.min() >= -1.0 and action.max() <= 1.0
    assert ((action - mean).abs() <= 0.3 + 1e-6).all()
    assert 0.15 < (action[:, 1] - mean[:, 1]).std().item() < 0.2  # clipping trims the tails a little
    action.sum().backward()
    assert (mean.grad == 1.0).all()


def test_obs_normalizer_matches_batch_statistics():
    gen = torch.Generator().manual_seed(0)
    data = torch.randn(300, 4, generator=gen) * torch.tensor([1.0, 10.0, 0.1, 3.0]) + 5.0
    norm = ObsNormalizer(4, clip=100.0, eps=0.0)
    for chunk in data.split([7, 100, 193]):
        norm.update(chunk)
    torch.testing.assert_close(norm.mean, data.mean(0))
    torch.testing.assert_close(norm.var, data.var(0, unbiased=False))
    assert norm.count.item() == 300
    out = norm(data)
    torch.testing.assert_close(out.mean(0), torch.zeros(4), atol=1e-5, rtol=0)
    torch.testing.assert_close(out.std(0, unbiased=False), torch.ones(4), atol=1e-4, rtol=0)
    assert ObsNormalizer(4, clip=2.0)(torch.full((1, 4), 50.0)).max().item() == 2.0


def test_project_to_sphere_radius():
    x = torch.randn(6, 16)
    torch.testing.assert_close(project_to_sphere(x).norm(dim=-1), torch.full((6,), 4.0))
