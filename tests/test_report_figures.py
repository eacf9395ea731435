"""The report figures, tested by their data: every line equals an array of the file.

Uses the session's golden short run (tests/conftest.py: 3 iterations of
T = 1 s of the paper case, made by the real engine and writer).
"""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.figure import Figure

from ailc_cli.report.context import ReportError
from ailc_cli.report.figures import (
    FIGURES,
    fig_boundary_layer,
    fig_control,
    fig_convergence,
    fig_observer,
    fig_parameters,
    fig_terms,
    fig_tracking,
    fig_tracking_error,
)
from ailc_cli.report.style import caption_of
from ailc_cli.storage.reader import load_results


@pytest.fixture(scope="module")
def data(small_run):
    return load_results(small_run)


@pytest.fixture(scope="module")
def checked(small_run_checked):
    return load_results(small_run_checked)


def lines(ax, prefix: str):
    """The lines of ``ax`` whose label starts with ``prefix``."""
    found = [ln for ln in ax.get_lines() if ln.get_label().startswith(prefix)]
    assert found, f"no line labelled {prefix!r} in {[ln.get_label() for ln in ax.get_lines()]}"
    return found


def one_line(ax, prefix: str):
    found = lines(ax, prefix)
    assert len(found) == 1
    return found[0]


def assert_labelled(fig: Figure) -> None:
    """Every panel has axis labels with units, the figure a legend and a caption."""
    for ax in fig.axes:
        siblings = ax.get_shared_x_axes().get_siblings(ax)  # stacked panels label only the bottom one
        assert any(a.get_xlabel() for a in siblings), "x axis without label"
        assert "(" in ax.get_ylabel() and ")" in ax.get_ylabel(), f"y label without units: {ax.get_ylabel()!r}"
    assert fig.legends and fig.legends[0].get_texts(), "figure without legend"
    assert caption_of(fig)


@pytest.mark.parametrize("name", list(FIGURES))
def test_every_figure_is_a_labelled_figure_with_caption(data, name):
    spec = FIGURES[name]
    if not spec.available(data):  # a figure of another kind (pd_ilc's feedforward: tests/test_baselines.py)
        assert name == "feedforward" and "uff" not in data.signals
        return
    fig = spec.make(data, 2 if spec.at_iteration else None)
    assert isinstance(fig, Figure)
    assert_labelled(fig)
    cap = caption_of(fig)
    assert "paper" in cap and "dt = 2.5e-05 s" in cap and "record_dt = 0.001 s" in cap and "status complete" in cap
    assert ("iteration 2 of 3" in cap) if spec.at_iteration else ("iterations 1–3" in cap)


def test_convergence_lines_are_the_stored_metrics(data):
    fig = fig_convergence(data)
    j = np.arange(1, 4)
    for ax, metric in zip(fig.axes, ("sup_abs_ephi", "int_ephi_sq", "sup_abs_e_settled"), strict=True):
        assert ax.get_yscale() == "log"
        assert "iteration" in ax.get_xlabel()
        for i in range(2):
            ln = one_line(ax, f"joint {i + 1}")
            np.testing.assert_array_equal(ln.get_xdata(), j)
            np.testing.assert_array_equal(ln.get_ydata(), data.metrics[metric][:, i])
    assert "t_s = 0.5 s" in caption_of(fig)


def test_zero_values_are_marked_on_the_log_axis(data):
    # joint 2 stays in the layer in the first iterations of the golden run: sup|ephi| = 0 there
    zero = data.metrics["sup_abs_ephi"][:, 1] == 0
    assert zero.any(), "golden run changed: joint 2 no longer has sup|ephi| = 0; pick another zero case"
    fig = fig_convergence(data)
    marks = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "_zero"]
    assert len(marks) == 1
    np.testing.assert_array_equal(marks[0].get_xdata(), np.arange(1, 4)[zero])
    assert "value 0" in caption_of(fig)


@pytest.mark.parametrize("K", [1, 3, None])
def test_boundary_layer_shows_ea_inside_phi_at_iteration_k(data, K):
    fig = fig_boundary_layer(data, K)
    k = (K or 3) - 1
    t = data.time
    axes = np.array(fig.axes).reshape(2, 2)
    for i in range(2):
        ea, phi = data.signals["ea"][k, :, i], data.signals["phi"][k, :, i]
        for ax in axes[i]:
            ln = one_line(ax, f"$e_{{a,{i + 1}}}(t)$")
            np.testing.assert_array_equal(ln.get_xdata(), t)
            np.testing.assert_array_equal(ln.get_ydata(), ea)
            np.testing.assert_array_equal(one_line(ax, "_phi_upper").get_ydata(), phi)
            np.testing.assert_array_equal(one_line(ax, "_phi_lower").get_ydata(), -phi)
        # the second panel zooms on the start: a quarter of T = 1 s here
        assert axes[i, 1].get_xlim() == pytest.approx((0.0, 0.25))
        assert axes[i, 0].get_xlim() == pytest.approx((0.0, 1.0))
    assert f"iteration {K or 3} of 3" in caption_of(fig)


def test_tracking_error_both_panels_show_e(data):
    fig = fig_tracking_error(data, 2)
    for ax in fig.axes:
        for i in range(2):
            np.testing.assert_array_equal(one_line(ax, f"joint {i + 1}").get_ydata(), data.signals["e"][1, :, i])
    assert fig.axes[1].get_xlim()[0] == pytest.approx(0.5)  # t >= t_settle


def test_tracking_shows_q_against_qd(data):
    fig = fig_tracking(data, 3)
    for i, ax in enumerate(fig.axes):
        np.testing.assert_array_equal(one_line(ax, "desired").get_ydata(), data.reference["qd"][:, i])
        np.testing.assert_array_equal(one_line(ax, "actual").get_ydata(), data.signals["q"][2, :, i])
        np.testing.assert_array_equal(one_line(ax, "actual").get_xdata(), data.time)


def test_control_shows_the_stored_interval_averaged_u(data):
    fig = fig_control(data, 1)
    for i, ax in enumerate(fig.axes):
        np.testing.assert_array_equal(one_line(ax, f"$u_{{{i + 1}}}(t)$").get_ydata(), data.signals["u"][0, :, i])
        assert "N m" in ax.get_ylabel()
    assert "interval" in fig.legends[0].get_texts()[0].get_text()


def test_observer_shows_e_hat_and_e_tilde(data):
    fig = fig_observer(data, 2)
    for i, ax in enumerate(fig.axes):
        np.testing.assert_array_equal(one_line(ax, "observer output").get_ydata(), data.signals["e_hat"][1, :, i])
        np.testing.assert_array_equal(one_line(ax, "observation error").get_ydata(), data.signals["e_tilde"][1, :, i])


def test_parameters_start_from_the_initial_values(data):
    fig = fig_parameters(data)
    ax_w, ax_t = fig.axes
    w = one_line(ax_w, r"$\|W_j(T)\|_F$")
    np.testing.assert_array_equal(w.get_xdata(), np.arange(0, 4))
    assert w.get_ydata()[0] == pytest.approx(np.linalg.norm(data.parameters["W0"]))
    np.testing.assert_array_equal(w.get_ydata()[1:], data.metrics["norm_W"])
    for row, name in enumerate(("1", "m")):
        ln = one_line(ax_t, rf"$\theta_{{{name}}}$")
        np.testing.assert_array_equal(ln.get_ydata()[1:], data.parameters["theta_T"][:, row, 0])
        assert ln.get_ydata()[0] == data.parameters["theta0"][row, 0]


def test_terms_show_each_term_size(data):
    fig = fig_terms(data)
    for i, ax in enumerate(fig.axes):
        for prefix, metric in (
            ("filtered FNN", "sup_abs_fnn"),
            ("robust", "sup_abs_robust"),
            ("stabilization", "sup_abs_stab"),
        ):
            np.testing.assert_array_equal(one_line(ax, prefix).get_ydata(), data.metrics[metric][:, i])


def test_step_sensitive_metrics_are_marked_from_the_step_check(checked):
    flagged = checked.step_check["flagged"]
    fig = fig_convergence(checked)
    for ax, metric in zip(fig.axes, ("sup_abs_ephi", "int_ephi_sq", "sup_abs_e_settled"), strict=True):
        assert ax.get_title().endswith("†") == flagged[metric]
    assert ("step-sensitive" in caption_of(fig)) == any(flagged[m] for m in ("sup_abs_ephi", "int_ephi_sq"))


def test_unflagged_file_has_no_step_marks(data):
    assert data.step_check is None
    fig = fig_terms(data)
    assert "†" not in caption_of(fig)
    assert not any("†" in t.get_text() for t in fig.legends[0].get_texts())


@pytest.mark.parametrize("K", [0, 4, -1])
def test_iteration_out_of_range_is_a_user_error(data, K):
    with pytest.raises(ReportError, match="out of range.*1 to 3"):
        fig_tracking(data, K)


def test_label_overrides_the_run_name(data):
    assert caption_of(fig_control(data, label="printed gains")).startswith("printed gains ·")
