"""Networks: the paper's initialisation, sizes from config, export parity with the NumPy actor."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from crl2rt.cloud.networks import build_actor, build_critic, export_actor, linear_layers  # noqa: E402
from crl2rt.control.actor import NumpyActor, decode_blob  # noqa: E402


def test_actor_and_critic_sizes_follow_the_config(cfg):
    actor, critic = linear_layers(build_actor(cfg)), linear_layers(build_critic(cfg))
    assert [(m.in_features, m.out_features) for m in actor] == [(80, 64), (64, 64), (64, 4)]
    assert len(critic) == 7 and critic[0].in_features == 84 and critic[-1].out_features == 1


def test_xavier_uniform_gain_one_and_zero_biases(cfg):
    torch.manual_seed(0)
    for layer in linear_layers(build_critic(cfg)):
        bound = np.sqrt(6.0 / (layer.in_features + layer.out_features))
        w = layer.weight.detach().numpy()
        assert np.abs(w).max() <= bound and np.abs(w).max() > 0.9 * bound
        assert np.all(layer.bias.detach().numpy() == 0)


def test_exported_blob_runs_identically_on_the_edge(cfg):
    torch.manual_seed(1)
    actor = build_actor(cfg)
    shape = cfg.network.actor_shape(cfg.task.state_dim)
    weights = decode_blob(export_actor(actor, cfg), shape)
    numpy_actor, out = NumpyActor(shape), np.zeros(4)
    states = np.random.default_rng(0).uniform(-2, 2, (500, 80))
    with torch.no_grad():
        ref = actor(torch.as_tensor(states, dtype=torch.float32)).numpy()
    for s, r in zip(states, ref, strict=True):
        assert np.allclose(numpy_actor.infer(weights, s, out), r, atol=1e-6)


@pytest.mark.parametrize("act", ["tanh", "relu", "linear"])
def test_forward_and_backward_by_hand_are_autograd_to_the_bit(cfg, act):
    from crl2rt.cloud.networks import backward, forward, layers

    c = cfg.replace(**{"network.critic_activation": act, "network.actor_output": act})
    torch.manual_seed(2)
    actor, critic = build_actor(c), build_critic(c)
    s = torch.randn(37, 2, 89)[:, 0, 5:85]  # strided, as a sampled batch's states
    q = critic(torch.cat((s, actor(s)), 1))
    (q ** 2).mean().backward()  # autograd: both networks' gradients
    expected = [p.grad.clone() for p in [*actor.parameters(), *critic.parameters()]]
    anet, cnet = layers(actor), layers(critic)
    grads = [(torch.empty_like(lyr.weight), torch.empty_like(lyr.bias)) for lyr in anet + cnet]
    with torch.no_grad():
        a_in, c_in = [], []
        mu = forward(anet, s, a_in)
        out = forward(cnet, torch.cat((s, mu), 1), c_in)
        assert torch.equal(out, q)
        dx = backward(cnet, c_in, out, out * (2.0 / out.numel()), grads[len(anet):], need_input=True)
        backward(anet, a_in, mu, dx[:, 80:], grads[:len(anet)])
    got = [g for pair in grads for g in pair]
    assert all(torch.equal(g, e) for g, e in zip(got, expected, strict=True))
