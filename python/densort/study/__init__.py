"""The study layer: the dissertation's experiments and its exact runs, their figures and
claims, and the Monte-Carlo sweeps and the robust tuning on them (docs/experiments.md,
docs/sweeps.md, docs/architecture.md "Modules")."""
