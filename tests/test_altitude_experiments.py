"""The classical altitude hold, the step and saw-tooth measures, and the §5.5.2 experiments (Figures 4.7, 5.19, 5.21)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

control = pytest.importorskip("control")

from amrls.envs import altitude as al  # noqa: E402
from amrls.envs import altitude_lqr as lqr  # noqa: E402
from amrls.envs.flight import damping_from_overshoot, step_metrics  # noqa: E402
from amrls.experiments import EXPERIMENTS, reproduce, studies_for  # noqa: E402
from amrls.experiments import altitude as ae  # noqa: E402

P = al.DEFAULT_PARAMS
DEG = math.pi / 180


def test_lqr_is_python_controls_for_brysons_weights():
    A, B = al.system_matrices(P)
    Q = np.diag([1 / 100**2, 1 / 100**2, 1 / (10 * DEG) ** 2, 1 / (20 * DEG) ** 2, 1 / 100**2])
    R = np.array([[1 / (5 * DEG) ** 2]])
    K, _, poles = control.lqr(A, B, Q, R)
    design = lqr.lqr_design(P)
    assert design.K == pytest.approx(np.asarray(K), rel=1e-10) and np.all(design.poles.real < 0)
    lqi = lqr.lqr_design(P, integral=True)
    assert lqi.K.shape == (1, 6) and lqi.Q[5, 5] == pytest.approx(1 / (100 * 40) ** 2) and np.all(lqi.poles.real < 0)
    changed = lqr.lqr_design(al.altitude_params("changed"))
    assert not np.allclose(changed.K, design.K)
    with pytest.raises(ValueError, match="must be positive"):
        lqr.lqr_design(P, h_max=0.0)


def test_classical_flights():
    flights = ae.classical_flights(seconds=60.0)
    still = flights["no control"]
    assert np.all(still.h == 100.0) and still.failed_at == pytest.approx(40.0)  # static stability misses the deadline
    m = lqr.rollout_metrics(flights["LQR, unsaturated"], P)
    # §5.5.2's goals: overshoot < 10 %; the response settles (2 %) well inside the minute and returns to 0.
    assert math.isnan(flights["LQR, unsaturated"].failed_at) and 0 < m.overshoot < 10 and m.settling_time < 20
    assert m.steady_state_error < 1 and 0.5 < m.damping_ratio < 1
    for name in ("LQR, 15 angles", "LQI, unsaturated", "LQI, 15 angles"):
        assert math.isnan(flights[name].failed_at), name
    rounded = flights["LQR, 15 angles"]
    assert set(np.round(np.degrees(rounded.delta), 9)) <= set(al.ELEVATOR_DEGREES)


def test_damping_ratio_and_step_metrics_by_hand():
    assert damping_from_overshoot(100 * math.exp(-math.pi * 0.5 / math.sqrt(0.75))) == pytest.approx(0.5)
    assert damping_from_overshoot(0.0) == 1.0 and math.isnan(damping_from_overshoot(math.nan))
    t = np.arange(0, 40, 0.02)
    zeta, wn = 0.5, 1.0
    wd = wn * math.sqrt(1 - zeta**2)
    y = -100 * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t)))
    m = step_metrics(t, y, -100.0, np.zeros(t.size - 1), 0.02)
    assert m.overshoot == pytest.approx(16.3, abs=0.1) and m.damping_ratio == pytest.approx(0.5, abs=0.005)
    with pytest.raises(ValueError, match="nonzero finite step"):
        step_metrics(t, y, 0.0, np.zeros(1), 0.02)


def test_saw_tooth_of_a_made_saw_tooth():
    # 8 s of slow descent from 50 to 10 ft, 2 s of fast climb back: period 10 s, 80 % of the steps rewarded.
    t = np.arange(0, 100.0 + 1e-9, 0.02)
    phase = np.mod(t, 10.0)
    h = np.where(phase < 8.0, 50 - 5 * phase, 10 + 20 * (phase - 8.0))
    flight = lqr.Rollout(t, np.column_stack([np.zeros((t.size, 4)), h]), np.zeros(t.size - 1), math.nan)
    s = ae.saw_tooth(flight)
    assert s["rewarded"] == pytest.approx(0.8, abs=0.01) and s["period"] == pytest.approx(10.0, abs=0.05)
    assert s["shrink_phase"] == pytest.approx(8.0, abs=0.05) and s["grow_phase"] == pytest.approx(2.0, abs=0.05)
    assert s["swing"] == pytest.approx(40.0, abs=0.2) and s["measured"] == pytest.approx(100.0)
    failed = flight._replace(failed_at=50.0)  # measured only up to the first broken rule
    assert ae.saw_tooth(failed)["measured"] == pytest.approx(50.0)


def test_registered():
    assert studies_for(["figure-4.7", "figure-5.19"]) == [ae.STUDY] and EXPERIMENTS["figure-5.21"].studies == ()
    assert list(ae.CONDITIONS) == ["listing reward", "Eq. 5.9 reward", "Eq. 5.9 reward, limits only"]


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    out = tmp_path_factory.mktemp("altitude")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ae, "MAX_EPISODES", 40)
        return out, reproduce(["figure-4.7", "figure-5.19", "figure-5.21"], runs=2, seed=0, out=out)


def test_outputs(outputs):
    out, _ = outputs
    for exp_id in ("figure-4.7", "figure-5.19", "figure-5.21"):
        names = {p.name for p in (out / exp_id).iterdir()}
        assert {"report.md", "summary.json", f"{exp_id}.png", "step-response.md"} <= names
    rows = {(r["row"], r["column"]): r for r in json.loads((out / "figure-4.7" / "summary.json").read_text())}
    label = "SARSA(λ), listing reward"
    # The table is sparse: 40 episodes touch a few per cent of its 233,280 entries.
    assert 0 < rows[(label, "entries touched")]["mean"] < 0.05
    assert rows[(label, "deadline failures")]["mean"] + rows[(label, "limit failures")]["mean"] == pytest.approx(1.0)
    # Learning: the first episodes end on a limit within seconds; later ones last longer.
    steps = {}
    with open(out / "figure-4.7" / "episodes.csv") as handle:
        for row in (r for r in csv.DictReader(handle) if r["condition"] == "listing reward"):
            steps.setdefault(int(row["episode"]), []).append(int(row["steps"]))
    first, last = np.mean([steps[e] for e in range(1, 11)]), np.mean([steps[e] for e in range(31, 41) if e in steps])
    assert last > first
    table = (out / "figure-5.21" / "step-response.md").read_text()
    assert "| LQR, unsaturated | 1 (1) |" in table and "[goal 10]" in table
    saw = {(r["row"], r["column"]): r for r in json.loads((out / "figure-5.19" / "summary.json").read_text())}
    assert 0 <= saw[("SARSA(λ), Eq. 5.9 reward", "rewarded")]["mean"] <= 1
