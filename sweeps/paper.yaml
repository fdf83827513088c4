# The paper's comparison (Figure 2/3 style): SAC, DIAYN, EBE-AC(0.1), EBE-AC(0.2)+DIAYN on Pick-and-Lift.
# Run:  ebeac-sweep sweeps/paper.yaml            (rerun the same command to resume)
# Then: ebeac-report runs/sweeps/paper --out results/paper && ebeac-plot runs/sweeps/paper --out results/paper
algos: [sac, diayn, "ebeac:0.1", "ebeac-diayn:0.2"]
heuristics: ["distance,alignment,grasp"]
seeds: [0, 1, 2]
sweep_dir: runs/sweeps/paper
cpus_per_trial: 1
config:
  env_id: drake_env/PickAndLift-v0
  total_steps: 300000
  eval_every: 10000
  eval_episodes: 10
