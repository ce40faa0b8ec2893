"""The cross-section figure's four panels are four distinct snapshots, titled with their own times."""
import numpy as np
import pytest

from cratersim.analysis import figdata, paper, plots, report, synthetic

IMP = {"g": 9.8, "radius": 3e-3, "velocity": 300.0, "mass": 4 / 3 * np.pi * 27e-9 * 2700, "bulk_density": 1500.0}


def _picks(times, imp=IMP, t_contact=0.0):
    return figdata.pick_sections(np.asarray(times), t_contact, imp)


def test_targets_past_the_end_take_the_last_distinct_snapshots():
    k = paper.time_scale(IMP)
    # a run ending at 20 ms (scaled), its last snapshot written twice: the nearest snapshot to
    # 25 and to 40 ms (scaled) is for both the last one
    t = np.concatenate([np.arange(0, 21, 2) * 1e-3 * k, [20e-3 * k]])
    ps = _picks(t)
    idx = [p["index"] for p in ps]
    assert idx == sorted(set(idx)) and len(idx) == 4
    assert idx[-2:] == [9, 10]                             # 10: the first copy of the last time
    assert [p["time"] for p in ps] == [t[i] for i in idx]  # their true times
    assert ps[-1]["beyond_end"] and not ps[1]["beyond_end"]


def test_each_target_its_nearest_snapshot_when_they_are_distinct():
    t = np.linspace(0, 0.06, 61)
    ps = _picks(t, t_contact=0.0)
    k = paper.time_scale(IMP)
    for p, tp in zip(ps[1:], paper.SECTION_TIMES):
        assert p["time"] == pytest.approx(t[np.argmin(np.abs(t - k * tp))])
    assert ps[0]["index"] == 0


def test_too_few_snapshots_never_leave_the_run():
    ps = _picks([0.0, 0.001, 0.001])
    assert all(0 <= p["index"] <= 1 for p in ps)


def test_figure_has_four_panels_of_distinct_times(tmp_path):
    p = tmp_path / "run.h5"
    # a gravity four times lower: the paper's times scaled past this run's end of 40 ms
    synthetic.write_synthetic_impact(p, n_side=12, nz=6, crater_radius=6.0, n_snapshots=9, g=2.45)
    r = report.analyse_run(p)
    secs = r["figure_data"]["sections"]["sections"]
    assert len({s["index"] for s in secs}) == 4
    titles = []
    real = plots.plot_cross_sections.__globals__["_save"]

    def grab(fig, png):
        titles.extend(ax.get_title() for ax in fig.axes)
        return real(fig, png)
    plots.plot_cross_sections.__globals__["_save"] = grab
    try:
        plots.plot_cross_sections(r, tmp_path / "x.png")
    finally:
        plots.plot_cross_sections.__globals__["_save"] = real
    assert len(titles) == 4 and len(set(t.split("\n")[0] for t in titles)) == 4
    for s, title in zip(secs, titles):
        assert f"t = {1e3 * s['time']:.1f}" in title
