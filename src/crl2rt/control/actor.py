"""The NumPy actor: the weight-blob format, its validation, and allocation-free MLP inference.

Blob layout (little-endian; documented with an example in docs/weights-format.md):

    offset 0   4s   magic b"CRLW"
           4   u16  format version (1)
           6   u16  number of layers L
           8   L x (u32 in_dim, u32 out_dim, u8 activation, 3 pad bytes)   12 bytes each
           ..  for each layer: float32 W[out_dim, in_dim] row-major, then float32 b[out_dim]

Activations: 0 linear, 1 tanh, 2 relu. A layer computes y = act(W x + b). The blob must be
exactly as long as its header says; the layers must chain (in_dim of layer l+1 = out_dim of l)
and match the network the edge is configured for; every value must be finite. Decoding never
pickles and never trusts a length it has not checked.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from crl2rt.errors import WeightBlobError

MAGIC = b"CRLW"
FORMAT_VERSION = 1
ACTIVATIONS = {"linear": 0, "tanh": 1, "relu": 2}
_ACTIVATION_NAMES = {v: k for k, v in ACTIVATIONS.items()}
_HEADER = struct.Struct("<4sHH")
_LAYER = struct.Struct("<IIB3x")
MAX_LAYERS = 64
MAX_WIDTH = 4096


@dataclass(frozen=True)
class ActorWeights:
    """One validated set of actor parameters (float32), ready to install."""

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    activations: tuple[str, ...]

    @property
    def shape(self) -> tuple[tuple[int, int, str], ...]:
        """((in, out, activation), ...) per layer."""
        return tuple((w.shape[1], w.shape[0], a)
                     for w, a in zip(self.weights, self.activations, strict=True))


def encode_blob(weights: list[np.ndarray], biases: list[np.ndarray], activations: list[str]) -> bytes:
    """Serialise layers (W as (out, in), b as (out,)) into the blob format."""
    if not (len(weights) == len(biases) == len(activations)):
        raise WeightBlobError("weights, biases and activations must have one entry per layer")
    parts = [_HEADER.pack(MAGIC, FORMAT_VERSION, len(weights))]
    for w, act in zip(weights, activations, strict=True):
        if act not in ACTIVATIONS:
            raise WeightBlobError(f"unknown activation {act!r}; valid: {sorted(ACTIVATIONS)}")
        parts.append(_LAYER.pack(w.shape[1], w.shape[0], ACTIVATIONS[act]))
    for w, b in zip(weights, biases, strict=True):
        parts.append(np.ascontiguousarray(w, dtype="<f4").tobytes())
        parts.append(np.ascontiguousarray(b, dtype="<f4").tobytes())
    return b"".join(parts)


def decode_blob(blob: bytes | bytearray | memoryview,
                expected: tuple[tuple[int, int, str], ...] | None = None) -> ActorWeights:
    """Parse and validate a blob; ``expected`` is the configured ((in, out, act), ...)."""
    view = memoryview(blob)
    if len(view) < _HEADER.size:
        raise WeightBlobError(f"blob of {len(view)} bytes is shorter than its {_HEADER.size}-byte header")
    magic, version, n_layers = _HEADER.unpack_from(view, 0)
    if magic != MAGIC:
        raise WeightBlobError(f"bad magic {bytes(magic)!r}; expected {MAGIC!r}")
    if version != FORMAT_VERSION:
        raise WeightBlobError(f"format version {version} is not supported; expected {FORMAT_VERSION}")
    if not 1 <= n_layers <= MAX_LAYERS:
        raise WeightBlobError(f"layer count {n_layers} out of range 1..{MAX_LAYERS}")
    offset = _HEADER.size + n_layers * _LAYER.size
    if len(view) < offset:
        raise WeightBlobError(f"blob of {len(view)} bytes is truncated inside its layer table")
    layers = []
    for i in range(n_layers):
        d_in, d_out, act = _LAYER.unpack_from(view, _HEADER.size + i * _LAYER.size)
        if not (1 <= d_in <= MAX_WIDTH and 1 <= d_out <= MAX_WIDTH):
            raise WeightBlobError(f"layer {i}: size {d_in}x{d_out} out of range 1..{MAX_WIDTH}")
        if act not in _ACTIVATION_NAMES:
            raise WeightBlobError(f"layer {i}: unknown activation code {act}")
        if layers and layers[-1][1] != d_in:
            raise WeightBlobError(f"layer {i}: input {d_in} does not chain from output {layers[-1][1]}")
        layers.append((d_in, d_out, _ACTIVATION_NAMES[act]))
    if expected is not None and tuple(layers) != tuple(expected):
        raise WeightBlobError(f"network {layers} does not match the configured {list(expected)}")
    need = offset + 4 * sum(d_out * d_in + d_out for d_in, d_out, _ in layers)
    if len(view) != need:
        raise WeightBlobError(f"blob is {len(view)} bytes; its header describes {need}")
    weights, biases = [], []
    for d_in, d_out, _ in layers:
        w = np.frombuffer(view, dtype="<f4", count=d_out * d_in, offset=offset).reshape(d_out, d_in)
        offset += 4 * d_out * d_in
        b = np.frombuffer(view, dtype="<f4", count=d_out, offset=offset)
        offset += 4 * d_out
        weights.append(w.astype(np.float32))  # own, writable copies
        biases.append(b.astype(np.float32))
    for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
        if not (np.isfinite(w).all() and np.isfinite(b).all()):
            raise WeightBlobError(f"layer {i}: non-finite weights")
    return ActorWeights(tuple(weights), tuple(biases), tuple(a for _, _, a in layers))


def constant_blob(shape, kind: float | str) -> bytes:
    """A well-formed blob for ``shape`` whose every weight and bias is ``kind``, or ±9
    alternating for ``kind="alt"``: the saturating actors the edge's guard is tested on."""
    ws, bs = [], []
    for d_in, d_out, _ in shape:
        w, b = np.empty((d_out, d_in), np.float32), np.empty(d_out, np.float32)
        for a in (w, b):
            a.flat[:] = 9.0 * (1 - 2 * (np.arange(a.size) % 2)) if kind == "alt" else kind
        ws.append(w)
        bs.append(b)
    return encode_blob(ws, bs, [a for *_, a in shape])


def xavier_weights(shape: tuple[tuple[int, int, str], ...], seed: int = 0,
                   gain: float = 1.0) -> tuple[list[np.ndarray], list[np.ndarray], list[str]]:
    """Xavier-uniform W (bound gain * sqrt(6 / (in + out))) and zero b per layer, float32.

    The paper's initialisation (Section VI-B); ``encode_blob(*xavier_weights(shape))`` is a blob
    the edge accepts, for benchmarks and tests that run without the torch trainer.
    """
    rng = np.random.default_rng(seed)
    weights, biases, acts = [], [], []
    for d_in, d_out, act in shape:
        bound = gain * np.sqrt(6.0 / (d_in + d_out))
        weights.append(rng.uniform(-bound, bound, (d_out, d_in)).astype(np.float32))
        biases.append(np.zeros(d_out, dtype=np.float32))
        acts.append(act)
    return weights, biases, acts


class NumpyActor:
    """MLP inference by direct matrix products into preallocated buffers (no torch, no allocation)."""

    def __init__(self, shape: tuple[tuple[int, int, str], ...]) -> None:
        self.shape = tuple(shape)
        self._input = np.zeros(self.shape[0][0], dtype=np.float32)
        self._buffers = [np.zeros(d_out, dtype=np.float32) for _, d_out, _ in self.shape]

    def infer(self, weights: ActorWeights, state: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write mu(state) into ``out`` (float64, length of the last layer) and return it."""
        x = self._input
        x[:] = state
        ws = weights.weights
        bs = weights.biases
        acts = weights.activations
        buffers = self._buffers
        if len(ws) != len(buffers):
            raise ValueError(f"weights have {len(ws)} layers, this actor {len(buffers)}")
        for i in range(len(buffers)):  # indexed, not zip: no tuple per layer on the step path
            h = buffers[i]
            np.matmul(ws[i], x, out=h)
            h += bs[i]
            act = acts[i]
            if act == "tanh":
                np.tanh(h, out=h)
            elif act == "relu":
                np.maximum(h, 0.0, out=h)
            x = h
        out[:] = x
        return out
