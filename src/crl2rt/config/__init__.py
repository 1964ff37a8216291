"""Configuration: YAML files -> frozen, validated dataclasses with a stable hash.

``schema`` owns what each value means and what is valid; ``validate`` builds the dataclasses
from nested dicts, checking every value; ``loader`` reads and merges the YAML (schema and
loader both import validate; schema never imports loader). Import from here:
``from crl2rt.config import Config, load_config``; ``load_config(path=None, *, condition=None,
overrides=None)``.
"""

from crl2rt.config.loader import condition_names, load_config, schema_rows
from crl2rt.config.schema import (
    AeroConfig,
    APIDConfig,
    ComposerConfig,
    ConditionConfig,
    Config,
    ControllersConfig,
    EdgeConfig,
    InertiaConfig,
    LearnerConfig,
    MembraneConfig,
    MotorConfig,
    MRACConfig,
    NetworkConfig,
    PIDConfig,
    PlantConfig,
    ReferenceConfig,
    RunnerConfig,
    SimConfig,
    TandemConfig,
    TaskConfig,
    YawConfig,
)
from crl2rt.config.validate import build

__all__ = [
    "APIDConfig",
    "AeroConfig",
    "ComposerConfig",
    "ConditionConfig",
    "Config",
    "ControllersConfig",
    "EdgeConfig",
    "InertiaConfig",
    "LearnerConfig",
    "MRACConfig",
    "MembraneConfig",
    "MotorConfig",
    "NetworkConfig",
    "PIDConfig",
    "PlantConfig",
    "ReferenceConfig",
    "RunnerConfig",
    "SimConfig",
    "TandemConfig",
    "TaskConfig",
    "YawConfig",
    "build",
    "condition_names",
    "load_config",
    "schema_rows",
]
