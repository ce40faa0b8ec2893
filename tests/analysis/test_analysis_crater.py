"""Surface map, radial profile, crater depth/radius and the transient crater against known answers."""
import numpy as np
import pytest

from cratersim.analysis import crater, surface, synthetic

R_G = 1e-3


def test_height_map_is_column_max_of_z_plus_r_and_nan_where_empty():
    pos = np.array([[0.5, 0.5, 1.0], [0.6, 0.4, 3.0], [1.5, 0.5, 2.0], [0.5, 1.5, 0.2]])
    rad = np.array([0.1, 0.2, 0.3, 0.05])
    h = surface.surface_height_map(pos, rad, (0, 2, 0, 3), 1.0)
    assert h.shape == (2, 3)
    assert h[0, 0] == pytest.approx(3.2)
    assert h[1, 0] == pytest.approx(2.3)
    assert h[0, 1] == pytest.approx(0.25)
    assert np.isnan(h[1, 1]) and np.isnan(h[0, 2]) and np.isnan(h[1, 2])


def test_gap_drops_airborne_grains_but_keeps_a_touching_stack():
    # a stack of touching grains (tops 2, 4, 6) plus one grain far above (top 20)
    pos = np.array([[0.5, 0.5, 1.0], [0.5, 0.5, 3.0], [0.5, 0.5, 5.0], [0.5, 0.5, 19.0]])
    h_plain = surface.surface_height_map(pos, 1.0, (0, 1, 0, 1), 1.0)
    h_gap = surface.surface_height_map(pos, 1.0, (0, 1, 0, 1), 1.0, gap=4.0)
    assert h_plain[0, 0] == pytest.approx(20.0)
    assert h_gap[0, 0] == pytest.approx(6.0)
    # a grain within the gap still counts: bottom at 9 is 3 above the top 6
    pos2 = np.vstack([pos[:3], [[0.5, 0.5, 10.0]]])
    assert surface.surface_height_map(pos2, 1.0, (0, 1, 0, 1), 1.0, gap=4.0)[0, 0] == pytest.approx(11.0)


def test_non_finite_and_outside_grains_are_ignored():
    pos = np.array([[0.5, 0.5, 1.0], [np.nan, 0.5, 50.0], [5.0, 0.5, 50.0]])
    h = surface.surface_height_map(pos, 0.5, (0, 1, 0, 1), 1.0)
    assert h[0, 0] == pytest.approx(1.5)


def test_radial_profile_of_a_cone_is_its_azimuthal_mean():
    cell = 0.1
    xc = (np.arange(100) + 0.5) * cell
    d = np.hypot(xc[:, None] - 5.0, xc[None, :] - 5.0)
    h = 2.0 * d                                  # a cone: height = 2 x distance
    prof = surface.radial_profile(h, (5.0, 5.0), cell, 4.0, 20)
    assert np.allclose(prof.height, 2.0 * prof.r_mean, rtol=0, atol=1e-12)
    assert np.all(prof.count > 0)
    assert np.allclose(prof.r, np.arange(20) * 0.2 + 0.1)


def test_crater_radius_interpolates_linearly_to_the_level():
    r = np.array([1.0, 2.0, 3.0, 4.0])
    assert crater.crater_radius(r, [-2.0, -1.0, 1.0, 2.0], 0.0) == pytest.approx(2.5)
    assert crater.crater_radius(r, [-2.0, np.nan, 2.0, 3.0], 0.0) == pytest.approx(2.0)
    assert crater.crater_radius(r, [0.5, -1.0, 1.0, 2.0], 0.0) == 0.0       # no crater
    assert np.isnan(crater.crater_radius(r, [-3.0, -2.0, -1.0, -0.5], 0.0))  # wider than rmax


def test_a_single_noisy_bin_inside_the_crater_does_not_end_it():
    r = np.arange(1.0, 9.0)
    h = [-3.0, -2.0, 0.5, -1.5, -1.0, 1.0, 2.0, 2.0]
    assert crater.crater_radius(r, h, 0.0) == pytest.approx(2.8)               # the first crossing
    assert crater.crater_radius(r, h, 0.0, persist=3) == pytest.approx(5.5)    # the one that holds
    assert crater.crater_radius(r[:4], [-3.0, 1.0, -1.0, -1.0], 0.0, persist=3) == pytest.approx(1.75)  # none holds


@pytest.mark.parametrize("R0_grains", [6.0, 8.0, 10.5, 13.0, 17.3])
def test_carved_hemisphere_gives_its_radius_and_depth(R0_grains):
    rng = np.random.default_rng(3)
    pos, L = synthetic.lattice_bed(44, 44, 14, R_G, jitter=0.25, rng=rng)
    centre = (44 * R_G + 0.37 * R_G, 44 * R_G - 0.61 * R_G)
    R0 = R0_grains * R_G
    pos = synthetic.carve_hemisphere(pos, (*centre, L), R0)
    res = crater.measure_crater(pos, R_G, (0, 88 * R_G, 0, 88 * R_G), centre, L, R_G)
    # the grains lining the cavity stick out of it by up to one radius; the lattice layers are
    # two radii apart, so the floor lies within one radius of L - R0
    assert abs(res["radius"] - R0) <= 1.0 * R_G
    assert abs(res["depth"] - R0) <= 1.0 * R_G * (1 + 1e-9)


def test_flat_bed_has_no_crater():
    pos, L = synthetic.lattice_bed(20, 20, 5, R_G, jitter=0.25)
    res = crater.measure_crater(pos, R_G, (0, 40 * R_G, 0, 40 * R_G), (20 * R_G, 20 * R_G), L, R_G)
    assert res["radius"] == 0.0
    assert res["depth"] == pytest.approx(0.0, abs=1e-12)


def test_transient_crater_is_the_largest_radius_and_max_depth_the_deepest():
    t = np.arange(6.0)
    R = [0, 2, 3, 4, 5, 4.5]
    D = [0, 1, 3, 2.5, 2, 2]
    tr = crater.transient_crater(t, R, D)
    assert tr["max_depth"] == {"index": 2, "time": 2.0, "depth": 3.0, "radius": 3.0}
    assert tr["transient"] == {"index": 4, "time": 4.0, "radius": 5.0, "depth": 2.0}


def test_timeseries_of_a_synthetic_impact_follows_the_true_crater(tmp_path):
    p = tmp_path / "imp.h5"
    truth = synthetic.write_synthetic_impact(p)
    cs = crater.crater_timeseries(p)
    R = np.array(cs["radius"])
    D = np.array(cs["depth"])
    assert R[0] == 0.0 and abs(D[0]) < 1e-9                 # flat bed at contact
    assert np.all(np.abs(R[1:] - truth["radius"][1:]) <= 1.0 * R_G)
    assert np.all(np.abs(D - truth["depth"]) <= 1.0 * R_G)
    assert cs["max_depth"]["time"] == pytest.approx(truth["t_max_depth"])
    assert cs["transient"]["time"] == pytest.approx(truth["transient_time"])
    assert abs(cs["transient"]["radius"] - truth["transient_radius"]) <= 1.0 * R_G
    assert cs["level"] == truth["surface_height"]
    assert cs["box_xy"] == pytest.approx([0.0, 56 * R_G, 0.0, 56 * R_G])   # from the deck's box.size


def test_timeseries_needs_only_snapshots_grains_and_three_impact_attrs(tmp_path):
    import h5py

    from cratersim.io.schema import FORMAT, FORMAT_VERSION

    pos, L = synthetic.lattice_bed(30, 30, 8, R_G, jitter=0.2)
    centre = (30.3 * R_G, 29.8 * R_G)
    # the second snapshot has the grains of carve_hemisphere(pos, ..., 9 r); the removed ones nan
    keep = np.linalg.norm(pos - np.array([*centre, L]), axis=1) >= 9 * R_G
    p1 = pos.copy()
    p1[~keep] = np.nan
    with h5py.File(tmp_path / "min.h5", "w") as f:
        f.attrs.update(format=FORMAT, format_version=FORMAT_VERSION, kind="impact")
        f["grains/radius"] = np.full(len(pos), R_G)
        f["snapshots/time"] = [0.0, 0.01]
        f["snapshots/pos"] = np.stack([pos, p1])
        f.create_group("impact").attrs.update(surface_height=L, impact_point=centre, grain_radius=R_G)
    cs = crater.crater_timeseries(tmp_path / "min.h5")
    assert cs["radius"][0] == 0.0
    assert abs(cs["radius"][1] - 9 * R_G) <= R_G and abs(cs["depth"][1] - 9 * R_G) <= R_G * (1 + 1e-9)
    assert cs["time_since_contact"] is None
    assert cs["transient"]["index"] == 1
