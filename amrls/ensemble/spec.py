"""The description of an AMRLS ensemble (§3.2.2): :class:`EnsembleSpec`, and how plain data becomes one.

A spec names its learners (:class:`~amrls.learners.LearnerSpec`), its
aggregation rule, its weight method and its exploration; it is checked when it
is made, and :meth:`EnsembleSpec.compile` turns it into the arrays and codes the
kernels read (:class:`~amrls.ensemble.core.CompiledEnsemble`).
:meth:`EnsembleSpec.to_dict` / :meth:`EnsembleSpec.from_dict` are its plain form
(TOML, JSON, a saved agent's metadata).
"""

from __future__ import annotations

from dataclasses import MISSING, dataclass, field

import numpy as np

from amrls.aggregation.registry import RULES, resolve_rule
from amrls.aggregation.rules import RULE_KERNELS
from amrls.ensemble.core import CompiledEnsemble, kernel_set
from amrls.exploration.rules import ExplorationSpec
from amrls.learners.kernels import I_ALGORITHM, LEARNER_KERNELS
from amrls.learners.spec import ALGORITHMS, LearnerSpec
from amrls.weights.online import DEFAULT_WEIGHT_METHOD, WEIGHT_KERNELS, WEIGHT_METHODS, WeightSpec

# The default rule and weight method of an ensemble (EnsembleSpec, the command line, amrls.api): chosen by the rule
# of docs/ensemble-default.md, written before the runs (amrls.experiments.league.preregistered_choice on the
# dissertation's league at seed 1), and reported on the open league and at seed 0 there. The dissertation's
# experiments name theirs explicitly.
DEFAULT_RULE = "wbc"
DEFAULT_WEIGHTS = DEFAULT_WEIGHT_METHOD


@dataclass(frozen=True)
class EnsembleSpec:
    """An AMRLS ensemble: its learners, how they are aggregated and weighted, and how it explores.

    Attributes
    ----------
    learners:
        One :class:`LearnerSpec` per learner (m ≥ 1).
    rule:
        An aggregation rule name (see ``amrls.aggregation.RULES``), e.g.
        ``wmv``, ``wbc``, ``wap``, ``qv``; default :data:`DEFAULT_RULE` (``wbc``),
        chosen by the pre-registered rule of ``docs/ensemble-default.md``.
    weights:
        The on-line weight method (§3.4.2).
    exploration:
        The exploration rule applied to the aggregated scores (§2.1.6).
    """

    learners: tuple[LearnerSpec, ...]
    rule: str = DEFAULT_RULE
    weights: WeightSpec = field(default_factory=WeightSpec)
    exploration: ExplorationSpec = field(default_factory=ExplorationSpec)

    def __post_init__(self) -> None:
        learners = tuple(self.learners)
        if not learners:
            raise ValueError("an ensemble needs at least one learner")
        if not all(isinstance(spec, LearnerSpec) for spec in learners):
            raise ValueError("learners must be LearnerSpec instances")
        object.__setattr__(self, "learners", learners)
        object.__setattr__(self, "rule", resolve_rule(self.rule))
        if RULES[self.rule].needs_homogeneous_learners and len({s.algorithm for s in learners}) > 1:
            raise ValueError(
                f"rule {self.rule!r} averages Q-values, which needs homogeneous learners (§3.4.5); "
                f"got {', '.join(sorted({s.algorithm for s in learners}))}"
            )
        self.weights.arrays(len(learners))  # validates initial weights and stages against m
        # Every code has a kernel (a table entry without one is refused here, before anything compiles).
        RULE_KERNELS.check(RULES[self.rule].code, self.rule)
        for spec in learners:
            LEARNER_KERNELS.check(ALGORITHMS[spec.algorithm].code, spec.algorithm)
        WEIGHT_KERNELS.check(WEIGHT_METHODS[self.weights.method].code, self.weights.method)

    @property
    def m(self) -> int:
        return len(self.learners)

    @property
    def label(self) -> str:
        if self.m == 1:
            return self.learners[0].label
        return f"AMRLS[{self.rule.upper()}]({', '.join(s.label for s in self.learners)})"

    def compile(self) -> "CompiledEnsemble":
        ints, floats = zip(*(spec.param_rows() for spec in self.learners))
        method, wparams, initial, starts, stage_w = self.weights.arrays(self.m)
        info = RULES[self.rule]
        algorithms = [int(row[I_ALGORITHM]) for row in ints]
        return CompiledEnsemble(
            int_params=np.stack(ints),
            float_params=np.stack(floats),
            rule=info.code,
            weighted=info.weighted,
            explore=self.exploration.as_array(),
            weight_method=method,
            weight_params=wparams,
            initial_weights=initial,
            stage_starts=starts,
            stage_weights=stage_w,
            kernels=kernel_set(info.code, algorithms, method),
        )

    def to_dict(self) -> dict:
        return {
            "learners": [spec.to_dict() for spec in self.learners],
            "rule": self.rule,
            "weights": {**self.weights.__dict__, "stages": [list(s) for s in self.weights.stages]},
            "exploration": dict(self.exploration.__dict__),
        }

    @classmethod
    def from_dict(cls, data: dict) -> "EnsembleSpec":
        """Build a spec from plain data (a TOML or JSON document); unknown keys are errors."""
        if not isinstance(data, dict) or "learners" not in data:
            raise ValueError("an ensemble description needs a 'learners' list")
        unknown = set(data) - {"learners", "rule", "weights", "exploration"}
        if unknown:
            raise ValueError(f"unknown ensemble keys: {', '.join(sorted(unknown))}")
        if not isinstance(data["learners"], (list, tuple)):
            raise ValueError(f"'learners' must be a list of learner tables, got {data['learners']!r}")
        for key in ("weights", "exploration"):
            if not isinstance(data.get(key, {}), dict):
                raise ValueError(f"{key} must be a table of settings, got {data[key]!r}")
        learners = tuple(_from_fields(LearnerSpec, entry, "learner") for entry in data["learners"])
        weights = dict(data.get("weights", {}))
        for key in ("initial", "stages"):
            if key in weights and not isinstance(weights[key], (list, tuple)) and not (
                    key == "initial" and weights[key] is None):
                raise ValueError(f"weights {key} is a list, got {weights[key]!r} (on the command line, give it in "
                                 "a --config TOML file)")
        if weights.get("initial") is not None:
            weights["initial"] = tuple(weights["initial"])
        weights["stages"] = tuple(weights.get("stages", ()))  # each entry checked by WeightSpec
        return cls(
            learners=learners,
            rule=data.get("rule", DEFAULT_RULE),
            weights=_from_fields(WeightSpec, weights, "weights"),
            exploration=_from_fields(ExplorationSpec, data.get("exploration", {}), "exploration"),
        )


def _from_fields(cls, data, what):
    if not isinstance(data, dict):
        raise ValueError(f"{what} must be a table of settings, got {data!r}")
    allowed = set(cls.__dataclass_fields__)
    unknown = set(data) - allowed
    if unknown:
        raise ValueError(f"unknown {what} setting(s): {', '.join(sorted(unknown))}; allowed: {', '.join(sorted(allowed))}")
    missing = [name for name, f in cls.__dataclass_fields__.items()
               if name not in data and f.default is MISSING and f.default_factory is MISSING]
    if missing:
        raise ValueError(f"{what} setting(s) missing: {', '.join(missing)}")
    for name, value in data.items():
        _check_field_type(cls.__dataclass_fields__[name].type, value, f"{what} {name}")
    try:
        return cls(**data)
    except TypeError as exc:
        raise ValueError(f"invalid {what}: {exc}") from None


#: What a spec field of each simple annotation accepts from a TOML or JSON document (bool is not a number here).
_FIELD_TYPES = {"str": (str,), "float": (int, float), "int": (int,)}


def _check_field_type(annotation: str, value, what: str) -> None:
    """Refuse ``value`` for a field annotated ``str``/``float``/``int`` (or ``… | None``) of another type.

    Checked here, before the spec's own range checks, so that a ``null`` or a
    string where a number belongs is named in our words, not Python's.
    """
    kind, _, optional = annotation.partition(" | ")
    if kind not in _FIELD_TYPES or (value is None and optional == "None"):
        return
    if isinstance(value, bool) or not isinstance(value, _FIELD_TYPES[kind]):
        expected = {"str": "a name", "float": "a number", "int": "a whole number"}[kind]
        raise ValueError(f"{what} must be {expected}{' or absent' if optional else ''}, got {value!r}")
