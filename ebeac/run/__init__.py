"""Training runs: the trainer and its parts, ``ebeac-train`` and ``ebeac-sweep``."""
