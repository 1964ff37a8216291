"""What every run directory records about how it was made: the effective ``config.yaml`` and
the fields that say which run it is (seed, config hash, overrides, package version, time)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import yaml

from crl2rt.config.schema import Config


def run_record(cfg: Config, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    from crl2rt import __version__

    return {"crl2rt_version": __version__, "seed": cfg.seed, "config_hash": cfg.hash(),
            "condition": cfg.condition.name, "controller": cfg.edge.controller,
            "overrides": dict(overrides or {}),
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def write_config(out_dir: str | Path, cfg: Config) -> Path:
    """``config.yaml`` in ``out_dir``: every value the run used (load it with ``--config``)."""
    path = Path(out_dir) / "config.yaml"
    path.write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    return path


def check_writable(out_dir: str | Path, what: str = "--out") -> Path:
    """Create ``out_dir`` now, before any work, or raise a one-line Crl2rtError."""
    from crl2rt.errors import Crl2rtError

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".crl2rt-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise Crl2rtError(f"{what} {out}: cannot write there ({exc.strerror})") from None
    return out
