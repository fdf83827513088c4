# Issue 20 part 2, pre-registered in docs/plans/v1-diayn.md: DIAYN and EBE-AC(0.2)+DIAYN at lambda = 0.1 on
# PickAndLift-v1, seeds 0-4, 100k steps (the compute does not allow 300k: see the plan).
# Run:  nice -n 19 ebeac-sweep sweeps/v1-diayn.yaml       (after v1-main and v1-main-crossq, or on a core they
#       leave idle at a session's end: the plan's addenda; rerun to resume)
# Then: bash results/v1-diayn/make.sh
algos: [diayn, "ebeac-diayn:0.2"]
heuristics: ["distance,alignment,grasp"]
seeds: [0, 1, 2, 3, 4]
sweep_dir: runs/sweeps/v1-diayn
committed: results/v1-diayn/trials   # finished trials kept in git: a fresh clone skips them
cpus_per_trial: 1
config:
  env_id: drake_env/PickAndLift-v1
  total_steps: 100000
  utd: 0.5
  matmul_precision: highest
  diayn_lambda: 0.1
  eval_every: 10000
  eval_episodes: 10
