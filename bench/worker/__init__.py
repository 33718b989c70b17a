"""The worker: one job (or a population of seeds) trained in checkpointed chunks, its policies kept as data and
evaluated on every split, its episodes traced."""
