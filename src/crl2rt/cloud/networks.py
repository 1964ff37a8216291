"""Torch actor and critic, the paper's initialisation, and export to the edge's weight blob.

The actor's layers are ``network.actor_shape`` (80-64-64-4, tanh); the critic is an MLP on
[s, a] with the ``network.critic_hidden`` widths and one output (seven linear layers by
default, Fig. 8). Every linear layer: Xavier-uniform weights with ``learner.init_gain`` (1),
zero biases (Section VI-B); the actor's last layer is further scaled by
``learner.output_init_scale``.
"""

from __future__ import annotations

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
