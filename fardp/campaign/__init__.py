"""Campaigns: a committed YAML spec of an experiment of the paper (rows, tasks, demos, budget, seed blocks,
trials, training seeds, shared trainings, the τ rule, the equivalence margin), typed and validated here, and the
cells it resolves to. The lab (``backend.campaigns``) turns a spec into jobs."""
