"""A run that diverges in iteration 1: its report draws the diverged trial up to the blow-up."""

from __future__ import annotations

from html.parser import HTMLParser

import h5py
import numpy as np
import pytest
import scipy.io
from conftest import small_config
from html_helpers import check_page

from ailc_cli import run_experiment
from ailc_cli.export import export_results
from ailc_cli.report import write_report
from ailc_cli.report.diverged import fig_diverged, healthy_samples
from ailc_cli.storage.reader import load_results

BOUND = 0.4  # iteration 1 starts at q0 = [0.05, 0.3] and its q_2 passes 0.4 near t = 0.37 s (of 0.5)


@pytest.fixture(scope="module")
def diverged_first(tmp_path_factory):
    path = tmp_path_factory.mktemp("div1") / "div1.h5"
    s = run_experiment(
        small_config("simulation.T=0.5", "simulation.t_settle=0.25", f"simulation.divergence_bound={BOUND}"), path
    )
    assert s.status == "diverged" and s.iterations_completed == 0 and s.diverged_iteration == 1
    assert 0.0 < s.diverged_time < 0.5
    return path


def _h5_trial(path):
    with h5py.File(path, "r") as f:
        g = f["diverged"]
        return dict(g.attrs), {k: d[...] for k, d in g["signals"].items()}, f["time"][...]


def test_the_trial_is_cut_at_its_last_healthy_sample(diverged_first):
    attrs, sig, t = _h5_trial(diverged_first)
    finite = np.isfinite(sig["q"]).all(axis=1)
    n_ok = int(np.argmin(finite))  # the first NaN row
    assert n_ok > 2 and finite[:n_ok].all() and not finite[n_ok:].any()
    assert healthy_samples(load_results(diverged_first).diverged) == n_ok
    # what the divergence check saw: inside the bound while healthy, up to the divergence time
    assert np.abs(sig["q"][:n_ok]).max() <= BOUND and t[n_ok - 1] <= attrs["time"] + 1e-9


def test_report_draws_error_torque_and_layer_up_to_the_divergence(diverged_first, tmp_path):
    attrs, sig, t = _h5_trial(diverged_first)
    n_ok = int(np.argmin(np.isfinite(sig["q"]).all(axis=1)))
    fig = fig_diverged(load_results(diverged_first))
    axes = [ax for ax in fig.axes if ax.get_title()]
    titles = [ax.get_title() for ax in axes]
    assert titles == [
        f"DIVERGED trial, iteration 1: {w}"
        for w in ("tracking error", "torque", "auxiliary error in the boundary layer")
    ]
    for ax, name in zip(axes, ("e", "u", "ea"), strict=True):
        joints = [ln for ln in ax.lines if ln.get_label().startswith("joint")]
        assert len(joints) == 2
        for i, ln in enumerate(joints):
            np.testing.assert_array_equal(ln.get_xdata(), t[:n_ok])
            np.testing.assert_array_equal(ln.get_ydata(), sig[name][:n_ok, i])
        mark = [ln for ln in ax.lines if ln.get_label().startswith("divergence")]
        assert len(mark) == 1 and mark[0].get_xdata()[0] == pytest.approx(attrs["time"])
    r = write_report(diverged_first, tmp_path / "rep")
    assert list(r.figures) == ["diverged_trial"] and r.iteration is None
    assert r.figures["diverged_trial"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = r.markdown.read_text(encoding="utf-8")
    assert "## How it diverged" in md and f"Iteration 1 diverged at t = {attrs['time']:.4g} s" in md
    assert "No figures" not in md and "(diverged_trial.png)" in md

    class Imgs(HTMLParser):
        found: list = []

        def handle_starttag(self, tag, a):
            if tag in ("figure", "img"):
                self.found.append((tag, dict(a)))

    check_page(r.html)  # no raw Markdown, every link names a file of the report
    p = Imgs()
    p.feed(r.html.read_text(encoding="utf-8"))
    assert ("figure", {"id": "diverged_trial"}) in p.found
    assert any(tag == "img" and a["src"].startswith("data:image/png;base64,") for tag, a in p.found)


def test_export_of_the_diverged_trial(diverged_first, tmp_path):
    _, sig, _ = _h5_trial(diverged_first)
    r = export_results(diverged_first, "mat", out=tmp_path / "d.mat")
    assert r.iterations == [] and r.diverged and r.status == "diverged"
    m = scipy.io.loadmat(tmp_path / "d.mat")
    got = m["diverged"][0, 0]["signals"][0, 0]
    for name, arr in sig.items():
        np.testing.assert_array_equal(got[name].reshape(arr.shape), arr)


def test_divergence_at_t0_says_there_is_nothing_to_draw(tmp_path):
    path = tmp_path / "dead.h5"
    run_experiment(
        small_config("simulation.T=0.5", "simulation.t_settle=0.25", "simulation.divergence_bound=0.2"), path
    )
    r = write_report(path, tmp_path / "rep")
    md = r.markdown.read_text(encoding="utf-8")
    assert r.figures == {} and "## How it diverged" in md and "no trial to draw" in md
