# DIAYN skill-bonus weight sensitivity for claim 3 (EBE-AC(0.2)+DIAYN does best): at λ = 1 neither DIAYN variant
# ever held the cube in 100k steps (RESULTS.md); this reruns both at λ = 0.1 with the comparison's settings.
# Run:  ebeac-sweep sweeps/diayn-lambda.yaml      (rerun the same command to resume)
# Then: ebeac-report runs/sweeps/diayn-l0.1 results/paper-100k/trials --out results/diayn-l0.1 --diayn-lambda 0.1
algos: [diayn, "ebeac-diayn:0.2"]
heuristics: ["distance,alignment,grasp"]
seeds: [0, 1, 2]
sweep_dir: runs/sweeps/diayn-l0.1
cpus_per_trial: 1
config:
  env_id: drake_env/PickAndLift-v0
  total_steps: 100000
  utd: 0.5
  matmul_precision: medium
  diayn_lambda: 0.1
  eval_every: 10000
  eval_episodes: 10
