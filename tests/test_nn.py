"""CDN and SCN against their equations."""

import pytest
import torch as th
from torch.distributions import Normal, kl_divergence

from sb3_macd.nn.cdn import CognitionDifferenceNetwork, gumbel_keep, pairwise_gaussian_kl
from sb3_macd.nn.scn import GraphAttentionHop, SoftCommunicationNetwork, aggregate


def test_pairwise_kl_equals_torch_kl_divergence_elementwise():
    th.manual_seed(0)
    mu, logvar = th.randn(3, 5, 7), th.randn(3, 5, 7)
    ours = pairwise_gaussian_kl(mu, logvar)
    q = Normal(mu.unsqueeze(2), (0.5 * logvar).exp().unsqueeze(2))  # q_i, broadcast over j
    p = Normal(mu.unsqueeze(1), (0.5 * logvar).exp().unsqueeze(1))  # q_j
    reference = kl_divergence(q, p).sum(-1)
    assert ours.shape == (3, 5, 5)
    th.testing.assert_close(ours, reference, atol=1e-4, rtol=1e-4)
    assert th.all(ours.diagonal(dim1=1, dim2=2).abs() < 1e-4)


def test_binary_gumbel_matches_gumbel_softmax_distribution():
    th.manual_seed(0)
    logits = th.tensor([[1.5, -0.5], [0.0, 0.0], [-2.0, 1.0]]).repeat(20000, 1, 1)
    keep = gumbel_keep(logits[..., 0] - logits[..., 1], tau=1.0)
    assert set(keep.unique().tolist()) <= {0.0, 1.0}
    th.testing.assert_close(keep.mean(0), th.softmax(logits[0], -1)[:, 0], atol=0.01, rtol=0)


def test_gradients_reach_edge_map_f_through_the_hard_mask():
    th.manual_seed(0)
    cdn = CognitionDifferenceNetwork(obs_dim=8, hidden_dim=16, cognition_dim=4)
    scn = SoftCommunicationNetwork(16, n_heads=2, n_hops=1)
    obs, comm = th.randn(4, 5, 8), th.ones(4, 5, 5)
    out = cdn(obs, comm)
    assert set(out.edges.detach().unique().tolist()) <= {0.0, 1.0}
    nodes = th.randn(4, 5, 16)
    states, _ = scn(nodes, out.edges)
    states.pow(2).sum().backward()
    grads = [p.grad for p in cdn.edge_fn.parameters()]
    assert all(g is not None and g.abs().sum() > 0 for g in grads)


def test_kept_edges_never_leave_communication_range_and_self_is_kept():
    th.manual_seed(0)
    cdn = CognitionDifferenceNetwork(obs_dim=6)
    for deterministic in (False, True):
        comm = (th.rand(64, 7, 7) < 0.4).float()
        comm = th.maximum(comm, comm.transpose(1, 2))
        edges = cdn(th.randn(64, 7, 6), comm, deterministic=deterministic).edges
        off = 1 - th.eye(7)
        assert th.all(edges * off <= comm)
        assert th.all(edges.diagonal(dim1=1, dim2=2) == 1)


def test_deterministic_cdn_is_repeatable():
    cdn = CognitionDifferenceNetwork(obs_dim=6)
    obs, comm = th.randn(8, 4, 6), th.ones(8, 4, 4)
    a, b = cdn(obs, comm, deterministic=True), cdn(obs, comm, deterministic=True)
    assert th.equal(a.edges, b.edges) and th.equal(a.cognition, a.mu)


def test_vae_losses_are_reconstruction_l2_and_prior_kl():
    cdn = CognitionDifferenceNetwork(obs_dim=6, cognition_dim=3)
    obs = th.randn(2, 4, 6)
    out = cdn(obs, th.ones(2, 4, 4), deterministic=True)
    recon = cdn.decoder(out.mu)
    th.testing.assert_close(out.recon_loss, (recon - obs).pow(2).sum(-1).mean())
    prior = kl_divergence(Normal(out.mu, (0.5 * out.logvar).exp()), Normal(0.0, 1.0)).sum(-1).mean()
    th.testing.assert_close(out.prior_kl, prior)


def test_aggregate_equals_einsum():
    attention, z = th.softmax(th.randn(3, 6, 6, 4), 2), th.randn(3, 6, 4, 8)
    reference = th.einsum("bijh,bjhd->bihd", attention, z).reshape(3, 6, 32)
    th.testing.assert_close(aggregate(attention, z), reference)


def test_attention_softmax_only_over_kept_neighbours_and_isolated_agent_is_defined():
    th.manual_seed(0)
    hop = GraphAttentionHop(16, n_heads=4)
    mask = th.eye(4).unsqueeze(0).repeat(2, 1, 1)
    mask[0, 0, 1] = mask[0, 0, 2] = 1.0  # agent 0 of graph 0 listens to 1 and 2; agent 3 is alone
    out, attention = hop(th.randn(2, 4, 16), mask)
    assert attention.shape == (2, 4, 4, 4)
    assert th.isfinite(out).all()
    th.testing.assert_close(attention.sum(-1), th.ones(2, 4, 4))
    assert th.all(attention[0, :, 0, 3] == 0)
    assert th.all(attention[0, :, 0, :3] > 0)
    th.testing.assert_close(attention[:, :, 3, 3], th.ones(2, 4))  # alone: attends to itself only


def test_attention_is_equation_13_on_the_kept_set():
    th.manual_seed(1)
    hop = GraphAttentionHop(8, n_heads=2)
    h = th.randn(1, 3, 8)
    mask = th.tensor([[[1.0, 1.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 1.0]]])
    _, attention = hop(h, mask)
    z = hop.proj(h).view(1, 3, 2, 4)
    for head in range(2):
        for i in range(3):
            e = th.nn.functional.leaky_relu(
                (z[0, i, head] * hop.att_dst[head]).sum() + (z[0, :, head] * hop.att_src[head]).sum(-1), 0.2
            )
            e = e.masked_fill(mask[0, i] == 0, float("-inf"))
            th.testing.assert_close(attention[0, head, i], th.softmax(e, -1))


def test_self_only_hop_equals_the_identity_mask():
    th.manual_seed(0)
    hop = GraphAttentionHop(8, n_heads=2)
    h = th.randn(3, 4, 8, requires_grad=True)
    out, attention = hop(h, th.eye(4).expand(3, 4, 4))
    grad = th.autograd.grad(out.square().sum(), h)[0]
    out_self, attention_self = hop(h, None)
    th.testing.assert_close(out_self, out)
    th.testing.assert_close(attention_self, attention)
    th.testing.assert_close(th.autograd.grad(out_self.square().sum(), h)[0], grad)


def test_heads_must_divide_hidden_size():
    with pytest.raises(ValueError, match="divisible"):
        GraphAttentionHop(10, n_heads=4)


@pytest.mark.parametrize(
    "env_name, kwargs", [("navigation", {"n_agents": 6}), ("predator_prey", {"n_predators": 5, "n_preys": 2})]
)
def test_masked_reconstruction_is_the_mean_over_visible_slots_per_kind(env_name, kwargs):
    """The loss against a slot-by-slot reference loop: own features summed, then per kind each visible slot's
    squared error averaged over the visible slots; padding never counts; the same gradient."""
    from sb3_macd import make_vec_env
    from sb3_macd.envs.vec import env_obs_layout
    from sb3_macd.nn.entities import masked_reconstruction_loss

    env = make_vec_env(env_name, 3, seed=0, **kwargs)
    layout = env_obs_layout(env)
    obs = th.as_tensor(env.reset()["obs"], dtype=th.float32)
    recon = (obs + th.randn(obs.shape, generator=th.Generator().manual_seed(0))).requires_grad_()
    expected = []
    for team in range(obs.shape[0]):
        for agent in range(obs.shape[1]):
            o, r = obs[team, agent], recon[team, agent]
            total, offset = (r[: layout["own"]] - o[: layout["own"]]).pow(2).sum(), layout["own"]
            for _, width, slots in layout["kinds"]:
                starts = [offset + k * width for k in range(slots) if o[offset + (k + 1) * width - 1] > 0]
                errors = [(r[a : a + width] - o[a : a + width]).pow(2).sum() for a in starts]
                total = total + (sum(errors) / len(errors) if errors else 0.0)
                offset += width * slots
            expected.append(total)
    reference = th.stack(expected).mean()
    loss = masked_reconstruction_loss(recon, obs, layout)
    assert loss.item() == pytest.approx(reference.item(), rel=1e-5)
    (grad,) = th.autograd.grad(loss, recon)
    (reference_grad,) = th.autograd.grad(reference, recon)
    assert th.allclose(grad, reference_grad, atol=1e-7)
