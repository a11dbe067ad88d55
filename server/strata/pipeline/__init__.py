"""Pipeline stages: typed artifacts in, typed artifacts out, each with a dataclass config."""
