"""Configuration: YAML files -> frozen, validated dataclasses with a stable hash.

``schema`` owns what each value means and what is valid; ``loader`` reads the YAML and checks
it. Import from here: ``from crl2rt.config import Config, load_config``.
"""

from crl2rt.config.loader import build, condition_names, load_config, schema_rows
from crl2rt.config.schema import (
    AeroConfig,
    APIDConfig,
    ConditionConfig,
    Config,
    ControllersConfig,
    EdgeConfig,
    InertiaConfig,
    MembraneConfig,
    MotorConfig,
    MRACConfig,
    NetworkConfig,
    PIDConfig,
    PlantConfig,
    ReferenceConfig,
    SimConfig,
    TandemConfig,
    TaskConfig,
    YawConfig,
)

__all__ = [
    "APIDConfig",
    "AeroConfig",
    "ConditionConfig",
    "Config",
    "ControllersConfig",
    "EdgeConfig",
    "InertiaConfig",
    "MRACConfig",
    "MembraneConfig",
    "MotorConfig",
    "NetworkConfig",
    "PIDConfig",
    "PlantConfig",
    "ReferenceConfig",
    "SimConfig",
    "TandemConfig",
    "TaskConfig",
    "YawConfig",
    "build",
    "condition_names",
    "load_config",
    "schema_rows",
]
