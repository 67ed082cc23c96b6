"""mechanopore: 2D finite-size dissipative particle dynamics of capsules squeezed through
microfluidic constrictions, after Rajkamal & Vedantam (2021).

Public API::

    from mechanopore import load_config, Simulation
    cfg = load_config("examples/poiseuille.toml")
    summary = Simulation(cfg, "runs/poiseuille", seed=1).run()
"""

from importlib import metadata as _metadata

from mechanopore.config import ConfigError, RunConfig, dump_config, load_config, parse_config
from mechanopore.simulation import Simulation, SimulationError

try:
    __version__ = _metadata.version("mechanopore")
except _metadata.PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = [
    "ConfigError",
    "RunConfig",
    "Simulation",
    "SimulationError",
    "__version__",
    "dump_config",
    "load_config",
    "parse_config",
]
