"""One exception hierarchy for crl2rt: every error the package raises on purpose is a Crl2rtError."""

from __future__ import annotations


class Crl2rtError(Exception):
    """Base class of every deliberate crl2rt error."""


class ConfigError(Crl2rtError, ValueError):
    """A configuration value is unknown, of the wrong type or out of range.

    The message always names the key (dotted path), the bad value and what is valid.
    """

    def __init__(self, key: str, value: object, valid: str) -> None:
        self.key = key
        self.value = value
        self.valid = valid
        super().__init__(f"config key '{key}': got {value!r}; {valid}")

    def __reduce__(self):  # picklable: a cell's error crosses the process pool intact
        return type(self), (self.key, self.value, self.valid)


class PlantInputError(Crl2rtError, ValueError):
    """An action handed to the plant cannot be integrated (wrong shape or non-finite)."""


class SimulationError(Crl2rtError, RuntimeError):
    """The integrator failed to advance the plant (no convergence, non-finite state)."""


class WeightBlobError(Crl2rtError, ValueError):
    """An actor weight blob is malformed, does not match the configured network, or is not finite."""


class ProtocolError(Crl2rtError, ValueError):
    """A datagram that is rejected; ``reason`` is the counter it is filed under."""

    def __init__(self, reason: str, detail: str = "") -> None:
        self.reason = reason
        self.detail = detail
        super().__init__(f"{reason}: {detail}" if detail else reason)

    def __reduce__(self):
        return type(self), (self.reason, self.detail)


class HandshakeError(Crl2rtError):
    """The peer speaks another protocol version, plays the wrong role, or runs another config."""
