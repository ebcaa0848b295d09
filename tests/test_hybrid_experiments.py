"""The altitude HGATDRL experiments (Figures 4.8, 4.10, 5.20, 5.22) at a tiny size: outputs, rows, shared GARL."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("control")

from amrls.experiments import EXPERIMENTS, STUDY_SIZES, reproduce, studies_for  # noqa: E402
from amrls.experiments import hybrid as hy  # noqa: E402
from amrls.experiments.altitude import STEP_COLUMNS  # noqa: E402

IDS = ["figure-4.8", "figure-4.10", "figure-5.20", "figure-5.22"]
TINY = (("POPULATION", 4), ("GENERATIONS", 2), ("DAMPED_GENERATIONS", 1), ("N_EXEMPLARS", 20),
        ("START_ALTITUDES", (100.0, -100.0)), ("READINGS", ("features", "prototypes")), ("GARL_STEPS", 500),
        ("EPISODES", 2), ("FLIGHT_SECONDS", 12.0))
"""A tiny study with both readings of §4.3 (the default has prototype cells only)."""


def test_registered_with_their_study():
    assert all(i in EXPERIMENTS for i in IDS)
    assert studies_for(IDS) == [hy.STUDY] and STUDY_SIZES[hy.STUDY] == 8  # 4 on each plant
    amrls = hy.conditions()[hy.AMRLS]
    assert [s.lam for s in amrls.learners] == [0.8, 0.5, 0.3] and amrls.rule == "wmv"
    # the settings chosen at seed 1 (docs/hybrid.md): GARL's budget per plant and starts, the reading, on-line
    assert (hy.garl_config("bare").population, hy.garl_config("bare").generations) == (40, 100)
    assert hy.garl_config("damped").generations == 30 and hy.garl_config("damped").n_starts == 4
    assert hy.START_ALTITUDES == (100.0, -100.0, 50.0, -50.0) and hy.READINGS == ("features",)
    assert hy.EPISODES == 100 and (hy.EXPLORATION.start, hy.EXPLORATION.rate) == (0.1, 0.95)
    np.testing.assert_array_equal(hy.garl_starts()[:, 4], hy.START_ALTITUDES)
    assert not hy.garl_starts()[:, [0, 1, 2, 3, 5]].any()


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    out = tmp_path_factory.mktemp("hybrid")
    with pytest.MonkeyPatch.context() as mp:
        for name, value in TINY:
            mp.setattr(hy, name, value)
        written = reproduce(IDS, runs=2, seed=0, out=out)
    return out, written


def test_outputs_and_rows(outputs):
    out, written = outputs
    for exp_id in IDS:
        folder = out / exp_id
        assert {p.name for p in folder.iterdir()} >= {"report.md", "summary.json", "step-response.md",
                                                     f"{exp_id}.png"}
        rows = {(r["row"], r["column"]) for r in json.loads((folder / "summary.json").read_text())}
        assert all((row, "holds") in rows for row, column in rows if column in STEP_COLUMNS)
    records, _ = written["figure-4.10"]
    labels = {r.row for r in records}
    assert labels == {*hy.CLASSICAL} | {row + suffix for suffix in ("", ", damped plant") for row in (
        "GARL (EBP), frozen", "cloned table, before TD", hy.SINGLE, "cloned table, before TD, prototype cells",
        hy.SINGLE_P)}  # both readings of §4.3, on both plants
    columns = {r.column for r in records if r.row == hy.SINGLE}
    assert {"improves", "median error"} <= columns
    assert {r.row for r in written["figure-5.20"][0]} >= {hy.AMRLS, hy.AMRLS_P}
    assert {r.row for r in written["figure-5.22"][0]} >= {hy.AMRLS + ", changed A", hy.AMRLS_P + ", changed A",
                                                          "LQI (our design), 15 angles, changed A",
                                                          "autopilot (Franklin et al.), 15 angles, changed A"}


def test_conditions_share_the_garl_policy_of_each_run(outputs):
    from amrls.experiments.store import load_study, study_key
    from amrls.experiments import STUDIES

    out, _ = outputs
    with pytest.MonkeyPatch.context() as mp:
        for name, value in TINY:
            mp.setattr(hy, name, value)
        study = STUDIES[hy.STUDY]
        results = load_study(out, study_key(study.key, study.conditions(), runs=2, seed=0))
    for suffix in hy.PLANTS.values():  # the conditions on one plant share run r's GARL policy
        genomes = [rec.garl_genomes for label, rec in results.items() if hy._suffix(label)[1] == suffix]
        assert len(genomes) == 8 and all(np.array_equal(g, genomes[0]) for g in genomes)
        assert not np.array_equal(genomes[0][0], genomes[0][1])  # each run searched on its own stream
    damped = results[hy.SINGLE + ", damped plant"]
    assert not np.array_equal(damped.garl_genomes, results[hy.SINGLE].garl_genomes)
    flights = results[hy.SINGLE].garl_flights
    assert flights.shape == (2, 601, 6) and np.isfinite(flights[:, 0]).all()
    np.testing.assert_array_equal(results[hy.SINGLE_P].garl_flights, flights)
    # the prototype cells: the 20 exemplars and some of the records (which the sections reading clones all of)
    proto, sections = results[hy.SINGLE_P], results[hy.SINGLE]
    assert (proto.cloned_cells == proto.cloned_pairs).all() and (proto.cloned_cells > 20).all()
    assert (proto.cloned_pairs <= sections.cloned_pairs).all()


def test_the_damped_plant_is_the_pitch_damper_closed_and_the_printed_changed_a():
    from amrls.envs import altitude
    from amrls.envs.altitude_lqr import K_INNER

    A, B = altitude.system_matrices(hy.NOMINAL)
    damped, _ = altitude.system_matrices(hy.plant_params("damped"))
    np.testing.assert_allclose(damped, A - B @ K_INNER[None, :])
    changed, _ = altitude.system_matrices(hy.CHANGED)
    np.testing.assert_allclose(damped, changed, atol=0.15)  # 761.14 / 761, −4.412 / −4.41: the printed digits
    assert hy.plant_params("bare") is hy.NOMINAL
    with pytest.raises(ValueError, match="unknown plant"):
        hy.plant_params("stiff")


def _flight(h, failed=np.nan):
    from amrls.envs.altitude_lqr import Rollout

    h = np.asarray(h, dtype=float)
    states = np.zeros((len(h), 5))
    states[:, 4] = h
    return Rollout(np.arange(len(h)) * 0.02, states, np.zeros(len(h) - 1), failed)


def test_improves_and_median_error_judge_whole_flights():
    t = np.arange(5001) * 0.02
    slow = _flight(100 * np.exp(-t / 10))  # no overshoot, settles at ≈ 39 s
    fast = _flight(100 * np.exp(-t / 5))  # ≈ 20 s
    over = _flight(100 * np.exp(-t / 5) * np.cos(t / 3))  # overshoots
    broken = _flight(100 * np.exp(-t / 5), failed=30.0)
    assert hy.improves(fast, slow) and not hy.improves(slow, fast) and not hy.improves(slow, slow)
    assert hy.improves(slow, broken) and not hy.improves(broken, slow)  # a held flight beats one that breaks
    assert hy.improves(fast, over)  # less overshoot
    never = _flight(100 * np.exp(-t / 10) + 5)  # 5 ft short: never within 2 % of the target
    assert not hy.improves(never, never) and hy.improves(fast, never) and not hy.improves(never, fast)
    assert hy.median_error([fast, broken, broken]) != hy.median_error([fast, broken, broken])  # NaN: most break
    assert hy.median_error([fast, fast, broken]) == pytest.approx(0.0, abs=0.01)
