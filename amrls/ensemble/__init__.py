"""The AMRLS agent of §3.2.2: learners + aggregation + on-line weights + exploration.

Three concerns, one module each:

* :mod:`amrls.ensemble.spec`: :class:`EnsembleSpec`, the ensemble's
  description (learners, rule, weights, exploration) and its plain-data form;
* :mod:`amrls.ensemble.core`: the compiled core: :class:`CompiledEnsemble`,
  :class:`AgentState`, :class:`StepBuffers`, their allocation and the kernels
  of §3.2.2's step (:func:`ensemble_step`, :func:`select_action`,
  :func:`begin_episode`, :func:`end_episode`, ...), which every compiled loop
  (``amrls.runner``) and the agent run;
* :mod:`amrls.ensemble.agent` and :mod:`amrls.ensemble.persistence`: the
  step-at-a-time :class:`AMRLSAgent` for any environment with discrete
  actions, and its saving and loading (never a pickle).

Every public name of the former single module is importable from ``amrls.ensemble`` itself.
"""

from amrls.ensemble.core import (
    AgentState,
    CompiledEnsemble,
    StepBuffers,
    allocate_buffers,
    allocate_state,
    begin_episode,
    end_episode,
    ensemble_learn,
    ensemble_reward,
    ensemble_select,
    ensemble_step,
    learner_values,
    run_state,
    select_action,
)
from amrls.ensemble.spec import (
    DEFAULT_RULE,
    DEFAULT_WEIGHTS,
    EnsembleSpec,
)
from amrls.ensemble.persistence import SAVE_KIND, SAVE_VERSION
from amrls.ensemble.agent import GREEDY_STREAM, AMRLSAgent

__all__ = [
    "AMRLSAgent", "AgentState", "CompiledEnsemble", "DEFAULT_RULE", "DEFAULT_WEIGHTS", "EnsembleSpec",
    "GREEDY_STREAM", "SAVE_KIND", "SAVE_VERSION", "StepBuffers", "allocate_buffers", "allocate_state",
    "begin_episode", "end_episode", "ensemble_learn", "ensemble_reward", "ensemble_select", "ensemble_step",
    "learner_values", "run_state", "select_action",
]
