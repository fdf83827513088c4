# Issue 20 part 3, pre-registered in docs/plans/v1-reuse.md: heuristics reused on PickAndPlace-v4 (plan addenda), seeds 0-4.
# total_steps is set by the plan's rule from the learnability check (docs/plans/learnability-v1.md) in a commit of
# its own, before any of these runs starts; until then this file is refused (total_steps: 0).
# Run:  nice -n 19 ebeac-sweep sweeps/v1-reuse-pickandplace.yaml    (after parts 1 and 2; rerun to resume)
# Then: bash results/v1-reuse/make.sh
algos: [sac, "ebeac:0.1"]
heuristics: ["distance,alignment,grasp"]
seeds: [0, 1, 2, 3, 4]
sweep_dir: runs/sweeps/v1-reuse-pickandplace
cpus_per_trial: 1
config:
  env_id: drake_env/PickAndPlace-v4
  total_steps: 0
  utd: 0.5
  matmul_precision: highest
  eval_every: 10000
  eval_episodes: 10
