"""The numba cache key of the kernels: every kernel of cratersim/kernels is keyed by all the
package's files (kernels.jit.PACKAGE_STAMP), since a kernel inlines and links in kernels of the
other files, whose edits numba's per-file key would miss."""
import hashlib
import shutil

from cratersim import kernels as K
from cratersim.kernels import jit


def _stamp_of(folder):
    h = hashlib.sha256()
    for p in sorted(folder.glob("*.py"), key=lambda p: p.name):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def test_every_kernel_is_keyed_by_the_whole_package():
    from pathlib import Path
    assert jit.PACKAGE_STAMP == _stamp_of(Path(jit.__file__).parent)
    for fn in (K.advance, K.pair_forces, K.rebuild, K.integrate, K.elastic_energy, K.voxel_fill):
        loc = fn._cache._impl.locator
        assert type(loc).__name__.startswith("Package"), type(loc)
        assert loc.get_source_stamp() == jit.PACKAGE_STAMP


def test_an_edit_to_any_file_changes_the_key(tmp_path):
    from pathlib import Path
    pkg = tmp_path / "kernels"
    shutil.copytree(Path(jit.__file__).parent, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    assert jit._package_stamp(str(pkg)) == jit.PACKAGE_STAMP
    with open(pkg / "contact.py", "a") as f:  # the contact law, inlined into the pair pass
        f.write("\n# an edit\n")
    assert jit._package_stamp(str(pkg)) != jit.PACKAGE_STAMP


def test_functions_outside_the_package_keep_numba_s_key():
    from cratersim import packing
    assert not type(packing.sequential_pack._cache._impl.locator).__name__.startswith("Package")
