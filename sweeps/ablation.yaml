# Heuristic ablation for EBE-AC(0.1): each single family, leave-one-out from all, and all.
# Run:  ebeac-sweep sweeps/ablation.yaml         (rerun the same command to resume)
algos: ["ebeac:0.1"]
heuristics: [ablation]
seeds: [0, 1, 2]
sweep_dir: runs/sweeps/ablation
cpus_per_trial: 1
config:
  env_id: drake_env/PickAndLift-v0
  total_steps: 300000
  eval_every: 10000
  eval_episodes: 10
