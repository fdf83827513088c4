"""Where one env step's time goes: plant steps, contact queries, IK, observation, grasp readout, task, heuristics.

    python benchmarks/step_profile.py [--env drake_env/PickAndLift-v1] [--steps 1000] [--heuristics ...]

Random actions, episodes auto-reset, in one process. Each part is timed by wrapping the method that does it:

* ``plant_steps``: ``Simulator.AdvanceTo`` (the 5 discrete plant steps of a 50 ms control period: geometry queries,
  contact surfaces, the SAP solve, the PD actuators);
* ``contact_queries_est``: inside that, an estimate of the geometry part: one ``ComputeContactSurfacesWithFallback``
  on the step's final state, timed separately, times the plant steps per control step (not subtracted from
  ``plant_steps``: it is a part of it);
* ``ik``: ``_apply_action`` (two damped least-squares IK iterations for ``ee_delta``);
* ``observation``: ``_observe``; ``grasp_contacts``: reading the pad forces from the contact results
  (v1: ``PadForces.update``; v0: in the reward, ``finger_cube_forces``); ``task``: ``evaluate`` and
  ``compute_dense_reward`` (v1 only);
* ``heuristics``: the wrapper's ``HeuristicSet`` call; ``other``: the rest (Gymnasium wrappers, checks, Python).

Prints a JSON object on its last line (µs per step and share of the step for each part).
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym


class _Timer:
    def __init__(self):
        self.total = {}

    def wrap(self, obj, name: str, part: str):
        fn = getattr(obj, name)

        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.total[part] = self.total.get(part, 0.0) + time.perf_counter() - t0

        setattr(obj, name, timed)


class _TimedSimulator:
    """Delegates to a Drake Simulator, timing AdvanceTo."""

    def __init__(self, sim, timer: _Timer):
        self._sim, self._timer = sim, timer

    def __getattr__(self, name):
        return getattr(self._sim, name)

    def AdvanceTo(self, t):
        t0 = time.perf_counter()
        try:
            return self._sim.AdvanceTo(t)
        finally:
            self._timer.total["plant_steps"] = self._timer.total.get("plant_steps", 0.0) + time.perf_counter() - t0


def _contact_query_seconds(base, repeats: int = 50) -> float:
    """Seconds for one hydroelastic-with-fallback contact query of the scene's current state."""
    from pydrake.geometry import HydroelasticContactRepresentation

    s = base.scene
    query = s.scene_graph.get_query_output_port().Eval(s.scene_graph.GetMyContextFromRoot(s.context))
    t0 = time.perf_counter()
    for _ in range(repeats):
        query.ComputeContactSurfacesWithFallback(HydroelasticContactRepresentation.kPolygon)
    return (time.perf_counter() - t0) / repeats


def profile(env_id: str, steps: int, heuristics: str | None = "distance,alignment,grasp") -> dict:
    import drake_env  # noqa: F401

    env = gym.make(env_id)
    if heuristics:
        from heuristics import HeuristicObservation

        env = HeuristicObservation(env, heuristics)
    base, timer = env.unwrapped, _Timer()
    timer.wrap(base, "_apply_action", "ik")
    timer.wrap(base, "_observe", "observation")
    if hasattr(base, "pad_forces"):
        timer.wrap(base.pad_forces, "update", "grasp_contacts")
        timer.wrap(base, "evaluate", "task")
        timer.wrap(base, "compute_dense_reward", "task")
    else:
        timer.wrap(base, "finger_cube_forces", "grasp_contacts")
    if heuristics:
        hs = env.heuristic_set
        timer.wrap(hs, "__call__", "heuristics")  # instance attribute: the wrapper calls hs(obs)
        env.heuristic_set = _CallThrough(hs)
    env.reset(seed=0)
    base.scene.simulator = _TimedSimulator(base.scene.simulator, timer)
    env.action_space.seed(0)
    query_s, queries = 0.0, 0
    t0 = time.perf_counter()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if i % 50 == 0:  # sample the contact query cost along the run (its own time is taken out of the total)
            tq = time.perf_counter()
            query_s += _contact_query_seconds(base, 5)
            queries += 1
            t0 += time.perf_counter() - tq
        if terminated or truncated:
            tr = time.perf_counter()
            env.reset()
            t0 += time.perf_counter() - tr
    wall = time.perf_counter() - t0
    env.close()
    per_plant_step = round(base.physics.control_dt / base.physics.time_step)
    parts = dict(timer.total)
    parts["other"] = wall - sum(parts.values())
    out = {"env": env_id, "heuristic_set": heuristics, "steps": steps, "us_per_step": round(1e6 * wall / steps, 1)}
    for part, seconds in sorted(parts.items(), key=lambda kv: -kv[1]):
        out[part] = {"us": round(1e6 * seconds / steps, 1), "share": round(seconds / wall, 3)}
    est = per_plant_step * query_s / max(queries, 1)
    out["contact_queries_est"] = {"us": round(1e6 * est, 1), "share": round(est * steps / wall, 3)}
    return out


class _CallThrough:
    """Forwards attribute access to a HeuristicSet, and calls to its (timed) ``__call__`` attribute."""

    def __init__(self, hs):
        self._hs = hs

    def __getattr__(self, name):
        return getattr(self._hs, name)

    def __call__(self, obs):
        return self._hs.__dict__["__call__"](obs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="drake_env/PickAndLift-v1")
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--heuristics", default="distance,alignment,grasp", help="'' for no heuristic wrapper")
    args = parser.parse_args()
    print(json.dumps(profile(args.env, args.steps, args.heuristics or None)))


if __name__ == "__main__":
    main()
