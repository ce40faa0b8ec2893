"""Other codes' particle files (cratersim.io.foreign): LAMMPS data, LIGGGHTS / LAMMPS dumps and
text read into one form, sorted by id, each grain with its line; every bad file refused with
FILE:LINE: reason."""
import numpy as np
import pytest

from cratersim.errors import FileFormatError
from cratersim.io import foreign

# a LIGGGHTS `dump custom` file as the LIGGGHTS manual describes it: two frames, ids out of order
DUMP = """ITEM: TIMESTEP
0
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS ff ff ff
-0.01 0.01
-0.01 0.01
0 0.03
ITEM: ATOMS id type x y z vx vy vz fx fy fz omegax omegay omegaz radius
1 1 0 0 0.5 0 0 0 0 0 0 0 0 0 0.001
2 1 0 0 0.6 0 0 0 0 0 0 0 0 0 0.001
3 1 0 0 0.7 0 0 0 0 0 0 0 0 0 0.001
ITEM: TIMESTEP
5000
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS ff ff ff
-0.01 0.01
-0.01 0.01
0 0.03
ITEM: ATOMS id type x y z vx vy vz fx fy fz omegax omegay omegaz radius
3 2 0.004 -0.002 0.0011 0.1 0 -0.2 0 0 -1e-5 0 3.5 0 0.0011
1 1 -0.004 0.003 0.001 0 0 0 0 0 -1e-5 0 0 0 0.001
2 1 0.000 0.000 0.0031 0 0 -0.01 0 0 -1e-5 1 0 0 0.001
"""

DATA = """LAMMPS data file via write_data, atom_style sphere

3 atoms
1 atom types

-0.01 0.01 xlo xhi
-0.01 0.01 ylo yhi
0.0 0.03 zlo zhi

Masses

1 1.0

Atoms # sphere

2 1 0.002 2650 0.0 0.0 0.0031 0 0 0
1 1 0.002 2650 -0.004 0.003 0.001 0 0 0
3 1 0.0022 2650 0.004 -0.002 0.0011 0 0 0

Velocities

3 0.1 0 -0.2 0 3.5 0
1 0 0 0 0 0 0
2 0 0 -0.01 1 0 0
"""


def _write(tmp_path, text, name="f"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_liggghts_dump_last_frame(tmp_path):
    g = foreign.read(_write(tmp_path, DUMP, "bed.dump"), "liggghts-dump")
    assert g.ids.tolist() == [1, 2, 3]
    assert g.line.tolist() == [23, 24, 22]
    np.testing.assert_array_equal(g.radius, [0.001, 0.001, 0.0011])
    np.testing.assert_array_equal(g.pos[2], [0.004, -0.002, 0.0011])
    np.testing.assert_array_equal(g.vel[2], [0.1, 0, -0.2])
    np.testing.assert_array_equal(g.omg[:, 0], [0, 1, 0])
    assert g.types.tolist() == [1, 1, 2]
    np.testing.assert_array_equal(g.box, [[-0.01, 0.01], [-0.01, 0.01], [0, 0.03]])
    assert foreign.guess_format(DUMP.splitlines()) == "lammps-dump"


def test_lammps_data_matches_the_dump(tmp_path):
    d = foreign.read(_write(tmp_path, DATA, "bed.data"))
    assert d.fmt == "lammps-data"
    g = foreign.read(_write(tmp_path, DUMP, "bed.dump"))
    for k in ("ids", "radius", "pos", "vel", "omg", "box"):
        np.testing.assert_array_equal(getattr(d, k), getattr(g, k), err_msg=k)
    assert d.line.tolist() == [17, 16, 18]
    np.testing.assert_array_equal(d.density, [2650] * 3)


def test_text_header_delimiters_and_scale(tmp_path):
    txt = "# a benchmark bed, lengths in mm\nr, x, y, z\n1.0, 0, 0, 1.0\n\n1.5; 3, 0, 1.5\n"
    g = foreign.read(_write(tmp_path, txt), scale=1e-3)
    assert g.fmt == "text"
    np.testing.assert_allclose(g.radius, [1e-3, 1.5e-3], rtol=1e-15)
    np.testing.assert_allclose(g.pos, [[0, 0, 1e-3], [3e-3, 0, 1.5e-3]], rtol=1e-15)
    assert g.ids.tolist() == [1, 2] and g.line.tolist() == [3, 5] and g.box is None
    cols = foreign.read(_write(tmp_path, "title line\n2 0.5 0.5 2\n", "c"), columns="diameter,x,y,z", skip=1)
    assert cols.radius.tolist() == [1.0] and cols.pos.tolist() == [[0.5, 0.5, 2.0]]


def test_export_writes_17_digits_that_read_back_exactly(tmp_path):
    rng = np.random.default_rng(3)
    n = 50
    pos, vel, omg = rng.random((n, 3)) * 0.01, rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
    rad = 1e-3 * (1 + 0.1 * rng.random(n))
    box = np.array([[0.0, 0.012], [0.0, 0.012], [0.0, 0.03]])
    for fmt, w in (("lammps-data", foreign.write_lammps_data), ("text", foreign.write_text)):
        p = tmp_path / fmt
        w(p, "t", np.arange(1, n + 1), np.ones(n, np.int64), rad, np.full(n, 2650.0), pos, vel, omg, box, ["q"])
        g = foreign.read(p, fmt)
        for k, want in (("pos", pos), ("vel", vel), ("omg", omg), ("radius", rad), ("box", box)):
            np.testing.assert_array_equal(getattr(g, k), want, err_msg=f"{fmt} {k}")
        assert g.ids.tolist() == list(range(1, n + 1))


BAD = {
    "missing radius": ("text", "id x y z\n1 0 0 1\n", 1, "no column radius"),
    "non-numeric": ("text", "radius x y z\n0.001 0 0 0.001\n0.001 abc 0 0.003\n", 3,
                    "x = 'abc' is not a number"),
    "nan": ("text", "radius x y z\n0.001 0 0 0.001\n0.001 nan 0 0.003\n", 3, "x = nan: not a finite number"),
    "radius zero": ("text", "radius x y z\n0.001 0 0 0.001\n0 0 0 0.003\n", 3, "radius 0: must be > 0"),
    "duplicate id": ("text", "id radius x y z\n7 0.001 0 0 0.001\n7 0.001 0 0 0.003\n", 3,
                     "duplicate id 7 (also on line 2)"),
    "short row": ("text", "radius x y z\n0.001 0 0\n", 2, "3 fields, expected 4"),
    "no header": ("text", "0.001 0 0 0.001\n", 1, "no header line"),
    "data atom count": ("lammps-data", DATA.replace("3 atoms", "4 atoms"), 14,
                        "the Atoms section holds 3 lines, the header says 4 atoms"),
    "data atom style": ("lammps-data", DATA.replace("# sphere", "# atomic"), 14, "only atom_style sphere"),
    "data velocity missing": ("lammps-data", DATA.replace("2 0 0 -0.01 1 0 0\n", ""), 16,
                              "atom id 2 has no line in the Velocities section"),
    "dump truncated": ("liggghts-dump", DUMP.rsplit("\n", 2)[0] + "\n", 23,
                       "the last frame ends after 2 of its 3 atoms"),
    "dump triclinic": ("lammps-dump", DUMP.replace("BOX BOUNDS ff ff ff", "BOX BOUNDS xy xz yz ff ff ff"),
                       17, "triclinic"),
    "dump non-numeric": ("lammps-dump", DUMP.replace("0.0031 0 0 -0.01", "0.0031 0 0 x"), 24,
                         "vz = 'x' is not a number"),
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_refusals_name_file_line_and_reason(tmp_path, name):
    fmt, text, line, reason = BAD[name]
    p = _write(tmp_path, text, "bad.txt")
    with pytest.raises(FileFormatError) as e:
        foreign.read(p, fmt)
    msg = str(e.value)
    assert msg.startswith(f"{p}:{line}: "), msg
    assert reason in msg, msg


def test_binary_and_missing_files(tmp_path):
    p = tmp_path / "bed.restart"
    p.write_bytes(b"\x00\x01LIGGGHTS restart")
    with pytest.raises(FileFormatError, match=r"bed.restart:1: a binary file"):
        foreign.read(p)
    with pytest.raises(FileFormatError, match="no such file"):
        foreign.read(tmp_path / "none")
    with pytest.raises(FileFormatError, match="--format 'vtk'"):
        foreign.read(p, "vtk")
