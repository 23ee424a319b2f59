"""services/plots.py: the learning-curve band of section 4.3, over runs aligned on their steps."""
import numpy as np
import pytest

from services.plots import mean_and_band, t_quantile


@pytest.mark.parametrize("n_seeds, t", [(2, 12.706), (3, 4.303), (5, 2.776), (10, 2.262),
                                        (11, 2.228), (31, 2.042), (121, 1.980)])
def test_t_quantile_matches_the_printed_tables_for_any_number_of_seeds(n_seeds, t):
    assert t_quantile(0.975, n_seeds - 1) == pytest.approx(t, abs=5e-4)


@pytest.mark.lab7
def test_runs_are_averaged_at_the_steps_they_share_not_by_row_number():
    # Run a validates every 10 steps, run b every 20 and has lost its step-40 row.
    a = ([10, 20, 30, 40, 60], [1.0, 2.0, 3.0, 4.0, 6.0])
    b = ([20, 60], [4.0, 8.0])
    steps, mean, band = mean_and_band([a, b])
    np.testing.assert_array_equal(steps, [20, 60])
    np.testing.assert_allclose(mean, [3.0, 7.0])
    # n = 2: the half-width is t_{0.975, 1} s / sqrt(2), s = |a - b| / sqrt(2).
    expected = 12.706 * np.array([2.0, 2.0]) / 2
    assert np.allclose(band, expected, rtol=1e-4), (
        f"the 95 % half-width of two runs is {np.round(band, 3).tolist()}, not "
        f"t_0.975,1 · s / √2 = {np.round(expected, 3).tolist()}: with n runs, s / √n is "
        "estimated from n − 1 degrees of freedom, and Student's t for 1 of them is 12.7, not "
        "the normal 1.96. A band from few seeds is wide; a normal quantile makes it look "
        "narrow")


def test_runs_with_no_step_in_common_are_refused():
    with pytest.raises(ValueError, match="share no validation step"):
        mean_and_band([([10, 20], [1.0, 2.0]), ([15, 25], [1.0, 2.0])])


def test_fig5a_draws_the_reference_curve_and_the_claim_beside_the_runs(tmp_path, monkeypatch):
    from services import plots
    run = tmp_path / "run"
    run.mkdir()
    (run / "progress.csv").write_text("step,eval_return\n500,1.0\n1000,2.0\n")
    drawn = {}
    monkeypatch.setattr(plots, "_finish", lambda fig, ax, *args: drawn.update(
        {line.get_label(): line.get_xydata() for line in ax.get_lines()}))
    plots.learning_curves({"sac": [run]}, tmp_path / "f.png",
                          references={"authors": ((500, 1000), (0.2, 1.3))}, marks={"8K": 8000})
    np.testing.assert_array_equal(drawn["sac (1 run)"], [[500, 1.0], [1000, 2.0]])
    np.testing.assert_array_equal(drawn["authors"], [[500, 0.2], [1000, 1.3]])
    assert set(drawn["8K"][:, 0]) == {8000}


def test_a_runs_own_curve_shows_the_baselines_and_says_it_is_one_run(tmp_path, monkeypatch):
    # train.py's learning_curve.png of a run on the validation episodes of the training
    # ramp: the neutral action's and the feedback's levels beside it, titled as one run.
    import matplotlib.image
    from services import plots
    from envs import baselines
    run = tmp_path / "run"
    run.mkdir()
    (run / "progress.csv").write_text("step,eval_return\n500,1.0\n1000,2.0\n")
    drawn = {}
    real_finish = plots._finish

    def finish(fig, ax, xlabel, ylabel, title, path):
        drawn.update(title=title, lines={line.get_label() for line in ax.get_lines()})
        real_finish(fig, ax, xlabel, ylabel, title, path)

    monkeypatch.setattr(plots, "_finish", finish)
    plots.learning_curves({"sac": [run]}, tmp_path / "f.png", title="sac, seed 0",
                          levels=baselines.validation_levels("Laelaps-Ramp10-v0", 10))
    assert drawn["title"] == ("sac, seed 0 (one run: learning shows over most validations, "
                              "across seeds)")
    assert set(baselines.VALIDATION_LEVELS) <= drawn["lines"]
    assert matplotlib.image.imread(tmp_path / "f.png").shape[2] in (3, 4)
    assert baselines.validation_levels("Pendulum-v1", 10) == {}
    assert baselines.validation_levels("Laelaps-Ramp10-v0", 2) == {}     # other episodes


def test_the_default_band_runs_from_the_lowest_to_the_highest_run(tmp_path, monkeypatch):
    # Three seeds near the top of the task (about 3.25): the t band of their mean runs past
    # it (at step 500: 2.73 ± 4.30 · 0.64 / √3, up to 4.33), the range never leaves what
    # the runs reached.
    from services import plots
    runs = []
    for k, values in enumerate(([3.0, 3.2], [3.2, 3.1], [2.0, 3.25])):
        run = tmp_path / f"run{k}"
        run.mkdir()
        (run / "progress.csv").write_text("step,eval_return\n" + "".join(
            f"{500 * (i + 1)},{v}\n" for i, v in enumerate(values)))
        runs.append(run)
    drawn = {}
    monkeypatch.setattr(plots, "_finish", lambda fig, ax, xlabel, ylabel, title, path: drawn.update(
        band=ax.collections[0].get_paths()[0].vertices[:, 1], title=title))
    plots.learning_curves({"sac": runs}, tmp_path / "f.png")
    assert drawn["band"].min() == pytest.approx(2.0) and drawn["band"].max() == pytest.approx(3.25)
    assert "lowest to highest" in drawn["title"]
    plots.learning_curves({"sac": runs}, tmp_path / "f.png", band="t")
    assert drawn["band"].min() < 2.0 and drawn["band"].max() > 4.3
    assert "t interval" in drawn["title"]


def test_panels_draw_each_groups_curve_in_its_own_panel_with_the_levels_in_every_one(
        tmp_path, monkeypatch):
    from services import plots
    runs = {}
    for name, values in (("a", [1.0, 2.0]), ("b", [3.0, 3.5]), ("c", [0.5, 0.7])):
        runs[name] = tmp_path / name
        runs[name].mkdir()
        (runs[name] / "progress.csv").write_text(f"step,eval_return\n500,{values[0]}\n1000,{values[1]}\n")
    drawn = {}
    monkeypatch.setattr(plots, "_write", lambda fig, path: drawn.update(
        {ax.get_title(): {line.get_label(): [float(y) for y in line.get_ydata()] for line in ax.get_lines()}
         for ax in fig.axes}, title=fig._suptitle.get_text()))
    plots.learning_curve_panels({"SAC": {"ours": [runs["a"]], "peer": [runs["b"]]},
                                 "PPO": {"ours": [runs["c"]]}}, tmp_path / "f.png", "returns",
                                levels={"neutral": 2.855})
    assert drawn["SAC"] == {"ours (1 run)": [1.0, 2.0], "peer (1 run)": [3.0, 3.5],
                            "neutral": [2.855, 2.855]}
    assert drawn["PPO"] == {"ours (1 run)": [0.5, 0.7], "neutral": [2.855, 2.855]}
    assert drawn["title"] == "returns (mean; band: lowest to highest run)"
