"""Configuration: YAML files -> frozen, validated dataclasses with a stable hash.

``schema`` owns what each value means and what is valid; ``loader`` reads the YAML and checks
it. Import from here: ``from crl2rt.config import Config, load_config``.
"""

from crl2rt.config.loader import build, condition_names, load_config, schema_rows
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
