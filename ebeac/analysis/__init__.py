"""Reports across runs (no torch): runs, curves, tables, the paper's claims, the ablation, figures, the CLIs."""
