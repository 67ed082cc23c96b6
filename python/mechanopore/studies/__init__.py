"""Studies: the capsule transit protocol, the paper's study, and parameter sweeps."""
