# Issue 20 part 3, pre-registered in docs/plans/v1-reuse.md: heuristics reused on OffCentreLift-v1, seeds 0-4.
# total_steps: 200k by the plan's rule (its learnability run first reached 0.5 at 90k <= 100k; addendum).
# Run:  nice -n 19 ebeac-sweep sweeps/v1-reuse-offcentre.yaml    (after parts 1 and 2; rerun to resume)
# Then: bash results/v1-reuse/make.sh
algos: [sac, "ebeac:0.1"]
heuristics: ["distance,alignment,grasp", "distance,alignment,grasp,com"]
seeds: [0, 1, 2, 3, 4]
sweep_dir: runs/sweeps/v1-reuse-offcentre
committed: results/v1-reuse/offcentre/trials   # finished trials kept in git: a fresh clone skips them
cpus_per_trial: 1
config:
  env_id: drake_env/OffCentreLift-v1
  total_steps: 200000
  utd: 0.5
  matmul_precision: highest
  eval_every: 10000
  eval_episodes: 10
