"""z = f(s): Pinocchio kinematics and the registry of heuristic features (DESIGN.md, "Heuristics (z)").

``heuristics.available()`` lists the families; ``HeuristicSet.parse("distance,alignment,grasp")`` builds an
ordered set (``"all"``: every family); ``HeuristicObservation(env, spec)`` wraps a Gymnasium env so that
its observations are ``{"state": s, "heuristic": z}``. ``python -m heuristics`` prints the table of families.
"""

from .kinematics import Kinematics
from .registry import Heuristic, HeuristicSet, available
from .wrapper import HeuristicObservation

__all__ = ["Heuristic", "HeuristicObservation", "HeuristicSet", "Kinematics", "available"]
