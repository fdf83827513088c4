"""The algorithm registry: what the rest of the package may know about an algorithm, by its ``--algo`` name.

Plain data, no torch (``ebeac.config`` and the analysis modules read it). Everything that differs between
algorithms outside their learner is a field of :class:`AlgoSpec`; nothing else in the package asks which algorithm
it holds. A spec names its learner by an entry point ``"module:callable"`` (as Gymnasium's registry does), resolved
by :func:`ebeac.algos.learner.make_learner` on first use, so that reading the registry imports no learner.

Adding an algorithm: write its learner (a module in ``ebeac/algos/`` implementing
:class:`ebeac.algos.learner.Learner`) and one :func:`register` call below.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class AlgoSpec:
    """One algorithm as the trainer, sweeps, evaluation and reports see it."""

    name: str
    """The ``--algo`` value (``sac``, ``ebeac``, ...)."""
    label: Callable[[float, float | None], str]
    """Its name in tables and figures from (ε, DIAYN λ when it differs from the default, else None)."""
    needs_z: bool
    """Whether it has the heuristic-conditioned policy π_z (needs z = f(s), mixes its actions in with ε, Eq. 5)."""
    needs_skills: bool
    """Whether it has the DIAYN add-on (one skill per episode, a discriminator, the skill bonus)."""
    default_epsilon: float
    """ε when the config gives none (paper footnote 6 for the EBE-AC algos; 0 for the others)."""
    headline_policy: str
    """The policy whose evaluation is the run's headline number (``eval_headline_*``), fixed before any run."""
    learner: str
    """Entry point ``"module:callable"``; ``callable(config, state_dim, heuristic_dim, action_low, action_high)``
    returns the :class:`ebeac.algos.learner.Learner`."""


REGISTRY: dict[str, AlgoSpec] = {}
"""Every algorithm by name, in the order registered (the order of ``--algo`` choices)."""


def register(spec: AlgoSpec) -> AlgoSpec:
    if spec.name in REGISTRY:
        raise ValueError(f"algorithm {spec.name!r} is registered twice")
    REGISTRY[spec.name] = spec
    return spec


def get(name: str) -> AlgoSpec:
    """The spec of ``name``; ``ValueError`` (one line naming the valid ones) for an unknown name."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown algo {name!r}; valid: {', '.join(REGISTRY)}") from None


def names() -> tuple[str, ...]:
    return tuple(REGISTRY)


def _diayn(label: str, lam: float | None) -> str:
    """DIAYN labels carry λ when it is not the default (``DIAYN[λ=0.1]``), so that such runs are never pooled."""
    return label if lam is None else f"{label}[λ={lam:g}]"


_HEADLINE = "pi_s"
"""Choice: the headline is π_s for every algorithm, fixed before any run. For EBE-AC it is the policy that collects
1 − ε of the data and is the "SAC part" of the method; π_z is always evaluated and logged next to it. With DIAYN the
headline is the mean over all skills of that policy (no post-hoc choice of the best skill)."""
_FAMILY = "ebeac.algos.agent:Agent"

register(AlgoSpec("sac", lambda eps, lam: "SAC", False, False, 0.0, _HEADLINE, _FAMILY))
register(AlgoSpec("ebeac", lambda eps, lam: f"EBE-AC({eps:g})", True, False, 0.1, _HEADLINE, _FAMILY))
register(AlgoSpec("diayn", lambda eps, lam: _diayn("DIAYN", lam), False, True, 0.0, _HEADLINE, _FAMILY))
register(
    AlgoSpec("ebeac-diayn", lambda eps, lam: _diayn(f"EBE-AC({eps:g})+DIAYN", lam), True, True, 0.2, _HEADLINE, _FAMILY)
)
register(AlgoSpec("crossq", lambda eps, lam: "CrossQ", False, False, 0.0, _HEADLINE, "ebeac.algos.crossq:CrossQ"))
