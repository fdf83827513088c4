# Issue 20 part 3, pre-registered in docs/plans/v1-reuse.md: heuristics reused on PickAndPlace-v4 (plan addenda), seeds 0-4.
# total_steps: 300k by the plan's rule (v4's EBE-AC(0.1) learnability run first reached 0.5 at S = 190k > 100k;
# docs/plans/learnability-v1.md and the v1-reuse addendum).
# Run:  nice -n 19 ebeac-sweep sweeps/v1-reuse-pickandplace.yaml    (after parts 1 and 2; rerun to resume)
# Then: bash results/v1-reuse/make.sh
algos: [sac, "ebeac:0.1"]
heuristics: ["distance,alignment,grasp"]
seeds: [0, 1, 2, 3, 4]
sweep_dir: runs/sweeps/v1-reuse-pickandplace
committed: results/v1-reuse/pickandplace/trials   # finished trials kept in git: a fresh clone skips them
cpus_per_trial: 1
config:
  env_id: drake_env/PickAndPlace-v4
  total_steps: 300000
  utd: 0.5
  matmul_precision: highest
  eval_every: 10000
  eval_episodes: 10
