# Issue 20 part 1, pre-registered in docs/plans/v1-main.md: CrossQ on PickAndLift-v1, seeds 0-4, 300k (after v1-main).
# Run:  nice -n 19 ebeac-sweep sweeps/v1-main-crossq.yaml        (rerun the same command to resume)
# Then: bash results/v1-main/make.sh
algos: [crossq]
heuristics: ["distance,alignment,grasp"]
seeds: [0, 1, 2, 3, 4]
sweep_dir: runs/sweeps/v1-main-crossq
committed: results/v1-main/trials   # finished trials kept in git: a fresh clone skips them
cpus_per_trial: 1
config:
  env_id: drake_env/PickAndLift-v1
  total_steps: 300000
  utd: 0.5
  matmul_precision: highest
  eval_every: 10000
  eval_episodes: 10
