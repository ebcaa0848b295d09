"""TD learners of §3.3, linear over sparse binary features."""

from amrls.learners.spec import ALGORITHMS, AlgorithmInfo, LearnerSpec, resolve_algorithm

__all__ = ["ALGORITHMS", "AlgorithmInfo", "LearnerSpec", "resolve_algorithm"]
