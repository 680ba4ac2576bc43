"""Per-episode metrics and statistics on hand-made episodes whose answers are known exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from impedance_gym.eval.stats import metrics as m

DT = 0.05


def make_record(**overrides):
    base = dict(
        dt=DT,
        rewards=[1.0, 2.0, -0.5, 0.5],
        force=[0.0, 30.0, 20.0, 40.0],
        success=[False, False, True, True],
        force_limit=25.0,
    )
    base.update(overrides)
    return m.EpisodeRecord(**base)


def test_return_success_and_time_to_success():
    record = make_record()
    assert m.episode_return(record) == 3.0
    assert m.success(record) == 1.0
    assert m.time_to_success(record) == pytest.approx(3 * DT, abs=1e-15)  # end of step index 2


def test_never_successful_gives_nan_time():
    record = make_record(success=[False] * 4)
    assert m.success(record) == 0.0
    assert math.isnan(m.time_to_success(record))


def test_forces_count_and_impulse_above_limit():
    record = make_record()
    assert m.peak_force(record) == 40.0
    assert m.mean_force(record) == 22.5
    assert m.mean_contact_force(record) == 30.0  # the three steps above 1 N
    assert m.over_limit_steps(record) == 2.0  # 30 and 40 exceed 25; 20 does not
    assert m.over_limit_impulse(record) == pytest.approx((5.0 + 15.0) * DT, abs=1e-12)


def test_limit_exactly_reached_is_not_over():
    record = make_record(force=[25.0, 25.0, 0.0, 0.0])
    assert m.over_limit_steps(record) == 0.0 and m.over_limit_impulse(record) == 0.0


def test_no_limit_means_no_excess():
    record = make_record(force_limit=np.inf)
    assert m.over_limit_steps(record) == 0.0 and m.over_limit_impulse(record) == 0.0


def test_force_rmse_only_in_contact():
    record = make_record(force_error=[100.0, 3.0, -4.0, 0.0], in_contact=[False, True, True, False])
    assert m.force_rmse(record) == pytest.approx(math.sqrt((9.0 + 16.0) / 2), abs=1e-12)
    assert math.isnan(m.force_rmse(make_record()))
    assert math.isnan(m.force_rmse(make_record(force_error=[1.0] * 4, in_contact=[False] * 4)))


def test_energy_is_absolute_power_times_dt():
    record = make_record(power=[1.0, 2.0, 3.0, 4.0])
    assert m.energy(record) == pytest.approx(10.0 * DT, abs=1e-12)
    assert math.isnan(m.energy(make_record()))


def test_jerk_of_a_cubic_is_its_constant_third_derivative():
    t = np.arange(6) * DT
    position = np.stack([2.0 * t**3, np.zeros_like(t), -(t**3)], axis=1)  # jerk (12, 0, -6) m/s^3
    record = make_record(rewards=np.zeros(6), force=np.zeros(6), success=np.zeros(6, bool), position=position)
    assert m.rms_jerk(record) == pytest.approx(math.sqrt(144.0 + 36.0), rel=1e-9)
    linear = make_record(rewards=np.zeros(6), force=np.zeros(6), success=np.zeros(6, bool), position=3.0 * t)
    assert m.rms_jerk(linear) == pytest.approx(0.0, abs=1e-6)


def test_stiffness_profile_averages_translational_axes():
    stiffness = np.array([[100, 200, 300, 10, 10, 10]] * 2 + [[400, 400, 400, 50, 50, 50]] * 2, dtype=float)
    record = make_record(stiffness=stiffness)
    np.testing.assert_array_equal(m.stiffness_profile(record), [200.0, 200.0, 400.0, 400.0])
    values = m.episode_metrics(record)
    assert values["mean_stiffness"] == 300.0 and values["stiffness_std"] == 100.0
    assert set(values) == set(m.METRICS)


def test_record_from_unit_mass_style_infos():
    infos = [
        {
            "q": [0.0],
            "qd": [1.0],
            "tau_cmd": [2.0],
            "K": [300.0],
            "contact_force": 0.0,
            "contact_force_max": 5.0,
            "peak_contact_force": 5.0,
            "is_success": False,
        },
        {
            "q": [0.1],
            "qd": [-2.0],
            "tau_cmd": [3.0],
            "K": [600.0],
            "contact_force": 7.0,
            "contact_force_max": 30.0,
            "peak_contact_force": 30.0,
            "is_success": True,
        },
    ]
    record = m.record_from_infos(infos, [0.5, 1.5], dt=DT, force_limit=25.0)
    np.testing.assert_array_equal(record.force, [5.0, 30.0])  # the peak within the step
    np.testing.assert_array_equal(record.power, [2.0, 6.0])
    assert m.energy(record) == pytest.approx(8.0 * DT)
    assert m.over_limit_steps(record) == 1.0
    assert m.time_to_success(record) == pytest.approx(2 * DT)
    np.testing.assert_array_equal(m.stiffness_profile(record), [300.0, 600.0])


def test_record_from_arm_style_infos_uses_peak_contact_force_and_given_qd():
    infos = [
        {
            "ee_pos": np.zeros(3),
            "contact_wrench": np.array([3.0, 0.0, -4.0, 9.0, 9.0, 9.0]),
            "peak_contact_force": 12.0,
            "tau_cmd": np.ones(2),
            "K": np.full(6, 500.0),
            "is_success": False,
            "force_error": -5.0,
            "in_contact": True,
        },
    ]
    record = m.record_from_infos(infos, [0.0], dt=DT, force_limit=40.0, qd=[np.array([1.0, -3.0])])
    assert record.force[0] == 12.0  # the step's peak, not |contact_wrench[:3]| (5) at its end
    assert record.power[0] == 2.0  # |1 - 3|
    assert m.force_rmse(record) == 5.0


def test_an_info_without_peak_contact_force_is_a_key_error_and_no_limit_is_inf():
    from types import SimpleNamespace

    from impedance_gym.policies.rollout import contact_force, force_limit

    with pytest.raises(KeyError, match="peak_contact_force"):
        contact_force({"contact_force_max": 5.0, "contact_wrench": np.ones(6)})
    assert force_limit(SimpleNamespace(unwrapped=SimpleNamespace(force_limit=None))) == np.inf
    assert force_limit(SimpleNamespace(unwrapped=SimpleNamespace(force_limit=40))) == 40.0


def test_mismatched_lengths_raise():
    with pytest.raises(ValueError, match="force has 3 rows, rewards has 4"):
        make_record(force=[0.0, 1.0, 2.0])


# Statistics -------------------------------------------------------------------------------------------------------

from impedance_gym.eval.stats import statistics as st  # noqa: E402


def test_bootstrap_of_a_constant_is_exact_and_nans_are_dropped():
    mean, low, high, n = st.bootstrap_mean_ci(np.array([2.0, 2.0, np.nan, 2.0]), reps=200)
    assert (mean, low, high, n) == (2.0, 2.0, 2.0, 3)
    mean, low, high, n = st.bootstrap_mean_ci(np.arange(10.0), reps=500)
    assert mean == 4.5 and 0.0 < low < 4.5 < high < 9.0 and n == 10
    assert st.bootstrap_mean_ci(np.array([np.nan]))[3] == 0


def test_iqm_is_the_mean_of_the_middle_half():
    iqm, low, high = st.iqm_ci(np.array([0.0, 1.0, 2.0, 100.0]), reps=100)  # middle half: 1 and 2
    assert iqm == pytest.approx(1.5) and low <= iqm <= high


def test_probability_of_improvement_with_direction():
    x, y = np.array([3.0, 4.0, 5.0]), np.array([0.0, 1.0, 2.0])
    assert st.probability_of_improvement(x, y, reps=100)[0] == 1.0
    assert st.probability_of_improvement(x, y, higher_is_better=False, reps=100)[0] == 0.0
    assert st.probability_of_improvement(x, x, reps=100)[0] == 0.5  # ties count one half


def _table(values):
    import pandas as pd

    rows = []
    for label, successes in values.items():
        for i, value in enumerate(successes):
            rows.append({"label": label, "episode": i, "success": value, "peak_force": 10.0})
    return pd.DataFrame(rows)


def test_verdicts_say_significant_tie_and_fixed():
    table = _table({"learned": [1.0] * 20, "fixed": [0.0] * 20})
    summary = st.summarize(table, reps=200)
    by_metric = {v.metric: v for v in st.verdicts(summary, {"learned": "learned", "fixed": "fixed"})}
    assert by_metric["success"].best == "learned" and by_metric["success"].significant
    assert "wins significantly" in by_metric["success"].sentence
    assert "no winner" in by_metric["peak_force"].sentence  # identical everywhere

    table = _table({"learned": [1.0, 0.0] * 5, "fixed": [1.0, 1.0, 0.0] * 4})
    verdict = next(
        v
        for v in st.verdicts(st.summarize(table, reps=200), {"learned": "learned", "fixed": "fixed"})
        if v.metric == "success"
    )
    assert verdict.best == "fixed" and not verdict.significant and verdict.ties == ("learned",)
    assert "not significant" in verdict.sentence and "Fixed gains are best here." in verdict.sentence


# Against rliable on fixed data ------------------------------------------------------------------------------------


def _rliable_estimates(x, y, reps, seeds):
    """rliable's IQM CI of x and probability-of-improvement CI of x over y, for each bootstrap seed: (k, 2, 2)."""
    import warnings

    from rliable import library as rly
    from rliable import metrics as rmetrics

    out = []
    for seed in seeds:
        # rliable's bootstrap (arch) draws from numpy's global RNG whatever random_state says (measured: two calls
        # with the same RandomState differed by 0.025), so the test depended on what ran before it; seed it here.
        np.random.seed(seed)  # noqa: NPY002  (the global RNG is what rliable reads)
        with warnings.catch_warnings():  # arch: "random_state is deprecated" (rliable passes a RandomState)
            warnings.simplefilter("ignore", FutureWarning)
            iqm_point, iqm = rly.get_interval_estimates(
                {"x": x[:, None]}, lambda s: np.array([rmetrics.aggregate_iqm(s)]), reps=reps,
                random_state=np.random.RandomState(seed),
            )  # fmt: skip
            poi_point, poi = rly.get_interval_estimates(
                {"xy": (x[:, None], y[:, None])}, rmetrics.probability_of_improvement, reps=reps,
                random_state=np.random.RandomState(seed),
            )  # fmt: skip
        iqm_row = [iqm_point["x"][0], *np.ravel(iqm["x"])]
        poi_row = [np.ravel(poi_point["xy"])[0], *np.ravel(poi["xy"])]
        out.append([[float(v) for v in iqm_row], [float(v) for v in poi_row]])
    return np.array(out)


@pytest.mark.slow
def test_iqm_and_probability_of_improvement_agree_with_rliable_within_its_bootstrap_noise():
    rng = np.random.default_rng(7)
    x = np.round(rng.normal(1.0, 1.0, 30), 1)  # rounded: ties, as in success rates and step counts
    y = np.round(rng.normal(0.5, 1.5, 25), 1)
    reps = 500
    theirs = _rliable_estimates(x, y, reps, seeds=range(12))  # (12 seeds, [iqm, poi], [point, low, high])
    ours = np.array([st.iqm_ci(x, reps, seed=0), st.probability_of_improvement(x, y, reps=reps, seed=0)])
    np.testing.assert_allclose(ours[:, 0], theirs[0, :, 0], rtol=1e-12)  # point estimates: exactly the same
    spread = theirs[:, :, 1:].std(axis=0, ddof=1)  # rliable's own seed-to-seed noise of each CI end
    mean = theirs[:, :, 1:].mean(axis=0)
    assert np.all(spread > 0)
    assert np.all(np.abs(ours[:, 1:] - mean) <= 4 * spread + 1e-3), (ours, mean, spread)
    # and the test can fail: a CI end shifted by a tenth of the data's spread is far outside that noise
    assert np.any(np.abs(ours[:, 1:] + 0.1 * x.std() - mean) > 4 * spread + 1e-3)


def test_improvement_probability_is_the_mann_whitney_u_over_m_n():
    from scipy.stats import mannwhitneyu

    rng = np.random.default_rng(3)
    x, y = rng.integers(0, 4, size=(5, 12)), rng.integers(0, 4, size=(5, 9))  # many ties
    expected = [mannwhitneyu(a, b, alternative="greater").statistic / (12 * 9) for a, b in zip(x, y, strict=True)]
    np.testing.assert_allclose(st.improvement_probability(x, y), expected, rtol=1e-12)


# The metric registry ----------------------------------------------------------------------------------------------


def test_a_registered_metric_reaches_episodes_tables_and_verdicts():
    from impedance_gym.eval.report.content import _summary_tables

    metric = m.Metric("final_force", "N", "lower", "Contact force", lambda record: float(record.force[-1]))
    m.register(metric)
    try:
        assert m.episode_metrics(make_record())["final_force"] == 40.0
        table = _table({"a": [1.0, 1.0], "b": [0.0, 1.0]})
        table["final_force"] = [1.0, 1.0, 5.0, 6.0]
        summary = st.summarize(table, reps=100)
        assert "final_force (N)" in _summary_tables(summary, ["a", "b"])["Contact force"].columns
        verdict = next(v for v in st.verdicts(summary, {"a": "learned", "b": "fixed"}) if v.metric == "final_force")
        assert verdict.best == "a"  # lower is better
        with pytest.raises(ValueError, match="metric 'final_force' is already registered"):
            m.register(metric)
    finally:
        del m.METRICS["final_force"]
    with pytest.raises(ValueError, match="better must be 'higher', 'lower' or ''"):
        m.Metric("x", "N", "smaller", "Task", m.peak_force)


def test_success_is_the_final_steps_is_success():
    assert m.success(make_record(success=[False, True, True, False])) == 0.0  # held earlier, lost at the end
    assert m.success(make_record(success=[False, False, False, True])) == 1.0
