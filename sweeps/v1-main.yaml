# Issue 20 part 1, pre-registered in docs/plans/v1-main.md: SAC and EBE-AC(0.1) on PickAndLift-v1, seeds 0-9, 300k.
# Run:  nice -n 19 ebeac-sweep sweeps/v1-main.yaml        (rerun the same command to resume)
# Then: bash results/v1-main/make.sh
algos: [sac, "ebeac:0.1"]
heuristics: ["distance,alignment,grasp"]
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
sweep_dir: runs/sweeps/v1-main
committed: results/v1-main/trials   # finished trials kept in git: a fresh clone skips them
cpus_per_trial: 1
config:
  env_id: drake_env/PickAndLift-v1
  total_steps: 300000
  utd: 0.5
  matmul_precision: highest
  eval_every: 10000
  eval_episodes: 10
