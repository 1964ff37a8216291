"""The NumPy actor: blob round trip, every malformed blob rejected, inference exact and allocation-free."""

from __future__ import annotations

import struct
import tracemalloc

import numpy as np
import pytest

from crl2rt.control.actor import NumpyActor, decode_blob, encode_blob
from crl2rt.errors import WeightBlobError

SHAPE = ((80, 64, "tanh"), (64, 64, "tanh"), (64, 4, "tanh"))


def _layers(seed=0, shape=SHAPE):
    rng = np.random.default_rng(seed)
    ws = [rng.normal(0, 0.3, (o, i)).astype(np.float32) for i, o, _ in shape]
    bs = [rng.normal(0, 0.1, o).astype(np.float32) for _, o, _ in shape]
    return ws, bs, [a for *_, a in shape]


def _reference(ws, bs, acts, x):
    h = np.asarray(x, dtype=np.float64)
    for w, b, a in zip(ws, bs, acts, strict=True):
        h = w.astype(np.float64) @ h + b
        h = np.tanh(h) if a == "tanh" else (np.maximum(h, 0) if a == "relu" else h)
    return h


def test_round_trip_preserves_every_value():
    ws, bs, acts = _layers()
    weights = decode_blob(encode_blob(ws, bs, acts), expected=SHAPE)
    assert weights.shape == SHAPE
    for a, b in zip(weights.weights + weights.biases, ws + bs, strict=True):
        assert np.array_equal(a, b)


def test_inference_equals_reference_to_1e_6():
    ws, bs, acts = _layers(1)
    weights = decode_blob(encode_blob(ws, bs, acts))
    actor = NumpyActor(SHAPE)
    out = np.empty(4)
    rng = np.random.default_rng(2)
    for _ in range(50):
        x = rng.uniform(-1.5, 1.5, 80)
        assert np.max(np.abs(actor.infer(weights, x, out) - _reference(ws, bs, acts, x))) < 1e-6


def test_relu_and_linear_layers():
    shape = ((3, 5, "relu"), (5, 2, "linear"))
    ws, bs, acts = _layers(3, shape)
    actor, out = NumpyActor(shape), np.empty(2)
    x = np.array([0.3, -1.0, 2.0])
    weights = decode_blob(encode_blob(ws, bs, acts), expected=shape)
    assert np.allclose(actor.infer(weights, x, out), _reference(ws, bs, acts, x), atol=1e-6)


def test_inference_allocates_nothing():
    weights = decode_blob(encode_blob(*_layers()))
    actor, out, x = NumpyActor(SHAPE), np.empty(4), np.zeros(80)
    actor.infer(weights, x, out)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for _ in range(2000):
        actor.infer(weights, x, out)
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    assert grown < 1024


def _blob():
    return encode_blob(*_layers())


@pytest.mark.parametrize("cut", [0, 5, 8, 20, 200, -1])
def test_truncated_blob_is_rejected(cut):
    blob = _blob()
    with pytest.raises(WeightBlobError):
        decode_blob(blob[:cut] if cut >= 0 else blob[:-1])


def test_trailing_bytes_are_rejected():
    with pytest.raises(WeightBlobError, match="bytes"):
        decode_blob(_blob() + b"\x00")


def test_non_finite_weights_are_rejected():
    ws, bs, acts = _layers()
    ws[1][3, 7] = np.nan
    with pytest.raises(WeightBlobError, match="non-finite"):
        decode_blob(encode_blob(ws, bs, acts))


def test_shape_mismatch_with_the_configured_network_is_rejected():
    with pytest.raises(WeightBlobError, match="configured"):
        decode_blob(_blob(), expected=((80, 32, "tanh"), (32, 4, "tanh")))


def test_bad_magic_version_activation_and_chaining_are_rejected():
    blob = bytearray(_blob())
    with pytest.raises(WeightBlobError, match="magic"):
        decode_blob(b"XXXX" + bytes(blob[4:]))
    bad_version = bytes(blob[:4]) + struct.pack("<H", 9) + bytes(blob[6:])
    with pytest.raises(WeightBlobError, match="version"):
        decode_blob(bad_version)
    bad_act = bytearray(blob)
    bad_act[8 + 8] = 7  # first layer's activation code
    with pytest.raises(WeightBlobError, match="activation"):
        decode_blob(bytes(bad_act))
    unchained = bytearray(blob)
    struct.pack_into("<I", unchained, 8 + 12, 63)  # second layer's input width
    with pytest.raises(WeightBlobError, match="chain"):
        decode_blob(bytes(unchained))


def test_random_bytes_only_ever_raise_weight_blob_error():
    rng = np.random.default_rng(5)
    blob = bytearray(_blob())
    rejected = 0
    for _ in range(300):
        mutated = bytearray(blob)
        for pos in rng.integers(0, 44, 3):  # header and layer table
            mutated[pos] = rng.integers(0, 256)
        try:
            assert decode_blob(bytes(mutated), expected=SHAPE).shape == SHAPE
        except WeightBlobError:
            rejected += 1
    assert rejected > 250


def test_documented_test_vector():
    blob = encode_blob([np.array([[1.0, 2.0]])], [np.array([0.5])], ["tanh"])
    assert blob.hex(" ") == ("43 52 4c 57 01 00 01 00 02 00 00 00 01 00 00 00 01 00 00 00 "
                             "00 00 80 3f 00 00 00 40 00 00 00 3f")
    out = NumpyActor(((2, 1, "tanh"),)).infer(decode_blob(blob), np.array([0.25, 0.5]), np.empty(1))
    assert out[0] == pytest.approx(np.tanh(0.25 + 1.0 + 0.5), abs=1e-6)
