"""On-line learning of the learners' weights (§3.4.2)."""

from amrls.weights.online import WEIGHT_METHODS, WeightMethodInfo, WeightSpec

__all__ = ["WEIGHT_METHODS", "WeightMethodInfo", "WeightSpec"]
