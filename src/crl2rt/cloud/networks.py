"""Torch actor and critic, the paper's initialisation, and export to the edge's weight blob.

The actor's layers are ``network.actor_shape`` (80-64-64-4, tanh); the critic is an MLP on
[s, a] with the ``network.critic_hidden`` widths and one output (seven linear layers by
default, Fig. 8). Every linear layer: Xavier-uniform weights with ``learner.init_gain`` (1),
zero biases (Section VI-B); the actor's last layer is further scaled by
``learner.output_init_scale``.

The learner's gradients are taken by hand (``forward``/``backward`` on the ``layers`` of a
network), not by autograd: without its graph and its per-node bookkeeping, and without the
critic's weight gradients in the actor step, which nothing uses. Each op is the one autograd
runs for ``nn.Linear`` and the activations, on tensors of the same layout, so the gradients are
autograd's to the bit (tests/cloud/test_networks.py; the learner's 100-update trajectory in
tests/cloud/test_learner_reference.py).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from crl2rt.config import Config
from crl2rt.control.actor import encode_blob

_ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU}


def _mlp(widths: list[int], activations: list[str]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, act in enumerate(activations):
        layers.append(nn.Linear(widths[i], widths[i + 1]))
        if act != "linear":
            layers.append(_ACTIVATIONS[act]())
    return nn.Sequential(*layers)


def _init(model: nn.Sequential, gain: float) -> None:
    for layer in model:
        if isinstance(layer, nn.Linear):
            nn.init.xavier_uniform_(layer.weight, gain=gain)
            nn.init.zeros_(layer.bias)


def linear_layers(model: nn.Sequential) -> list[nn.Linear]:
    return [m for m in model if isinstance(m, nn.Linear)]


class Layer(NamedTuple):
    """One linear layer of an MLP and the activation after it; ``weight_t`` is the transposed
    view F.linear multiplies by, made once (the parameters are updated in place)."""

    weight: torch.Tensor
    weight_t: torch.Tensor
    bias: torch.Tensor
    act: str


def layers(model: nn.Sequential) -> list[Layer]:
    """The linear layers of an MLP from ``_mlp``, each with the activation after it."""
    names = {cls: name for name, cls in _ACTIVATIONS.items()}
    out: list[Layer] = []
    for m in model:
        if isinstance(m, nn.Linear):
            out.append(Layer(m.weight, m.weight.detach().t(), m.bias, "linear"))
        else:
            out[-1] = out[-1]._replace(act=names[type(m)])
    return out


def forward(net: list[Layer], x: torch.Tensor, inputs: list | None = None) -> torch.Tensor:
    """The MLP on x as ``nn.Sequential`` computes it (F.linear is addmm on 2-D input); each
    layer's input is appended to ``inputs`` when given, for ``backward``. No graph: call under
    ``torch.no_grad`` or ``torch.inference_mode``."""
    for layer in net:
        if inputs is not None:
            inputs.append(x)
        x = torch.addmm(layer.bias, x, layer.weight_t)
        if layer.act == "tanh":
            x.tanh_()  # in place on addmm's fresh output: the same kernel, the same bits
        elif layer.act == "relu":
            x.relu_()
    return x


def backward(net: list[Layer], inputs: list, out: torch.Tensor, grad: torch.Tensor,
             grads: list | None = None, need_input: bool = False) -> torch.Tensor | None:
    """From dL/d(out) of ``forward(net, x, inputs)``: each layer's weight and bias gradients
    written into ``grads`` [(dW, db)] when given, and dL/dx returned when ``need_input``.
    As autograd: TanhBackward's tanh_backward, ReluBackward's threshold_backward,
    AddmmBackward's dW = g^T x, db = sum_0 g, dx = g W."""
    outputs = [*inputs[1:], out]
    for i in range(len(net) - 1, -1, -1):
        act = net[i].act
        if act == "tanh":
            grad = torch.ops.aten.tanh_backward(grad, outputs[i])
        elif act == "relu":
            grad = torch.ops.aten.threshold_backward(grad, outputs[i], 0)
        if grads is not None:
            dw, db = grads[i]
            torch.mm(grad.t(), inputs[i], out=dw)
            torch.sum(grad, 0, out=db)
        if i or need_input:
            grad = grad.mm(net[i].weight)
    return grad if need_input else None


def build_actor(cfg: Config) -> nn.Sequential:
    shape = cfg.network.actor_shape(cfg.task.state_dim)
    actor = _mlp([shape[0][0], *(d_out for _, d_out, _ in shape)], [a for *_, a in shape])
    _init(actor, cfg.learner.init_gain)
    with torch.no_grad():
        linear_layers(actor)[-1].weight.mul_(cfg.learner.output_init_scale)
    return actor


def build_critic(cfg: Config, action_dim: int = 4) -> nn.Sequential:
    hidden = list(cfg.network.critic_hidden)
    widths = [cfg.task.state_dim + action_dim, *hidden, 1]
    critic = _mlp(widths, [cfg.network.critic_activation] * len(hidden) + ["linear"])
    _init(critic, cfg.learner.init_gain)
    return critic


def export_actor(actor: nn.Sequential, cfg: Config) -> bytes:
    """The actor as an edge weight blob (float32 W, b per layer; docs/weights-format.md)."""
    shape = cfg.network.actor_shape(cfg.task.state_dim)
    layers = linear_layers(actor)
    weights = [lyr.weight.detach().to("cpu", torch.float32).numpy() for lyr in layers]
    biases = [lyr.bias.detach().to("cpu", torch.float32).numpy() for lyr in layers]
    return encode_blob([np.ascontiguousarray(w) for w in weights], biases, [a for *_, a in shape])
