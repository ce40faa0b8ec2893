"""Cold start: with an empty kernel cache the list rebuild and the time loop are compiled by a
helper process while this one compiles the force kernels (cratersim/kernels/precompile.py)."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
SCRIPT = f"""
import sys
sys.path.insert(0, {str(HERE.parent)!r})  # tests/: a subprocess, outside pytest's path
import numpy as np
from helpers.scenes import make_deck, make_simulation, cloud
from cratersim import kernels as K
from cratersim.kernels import precompile
cold = precompile._cold()
pos, rad, vel, omg = cloud(3, 1e-3, 0.1, 0.97, 0.2, 3, centre=(0.005, 0.005, 0.005))
deck = make_deck(radius=1e-3, count=len(rad), box=(0.01, 0.01, 0.02), restitution=0.5, friction=0.5,
                 walls=True, g=9.8, radius_spread=0.1)
sim = make_simulation(deck, pos, rad, vel=vel, omg=omg)
sim.advance(20)
hits = lambda f: sum(f.stats.cache_hits.values())
misses = lambda f: sum(f.stats.cache_misses.values())
print(cold, hits(K.rebuild), misses(K.rebuild), misses(K.pair_forces), precompile._cold(), hits(K.advance),
      misses(K.advance))
"""


def _run(cache, **env):
    e = dict(os.environ, NUMBA_CACHE_DIR=str(cache), **env)
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=e, timeout=600)
    assert r.returncode == 0, r.stderr
    # the kernels that take kernels as pointers compile without numba's "experimental" notice
    assert "NumbaExperimentalFeatureWarning" not in r.stderr, r.stderr
    return r.stdout.split()


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="the helper runs on a second core")
def test_cold_cache_compiles_on_two_processes_then_is_warm(tmp_path):
    cold, rebuild_hits, rebuild_misses, forces_misses, cold_after, advance_hits, advance_misses = \
        _run(tmp_path / "cache")
    assert cold == "True" and cold_after == "False"
    # the helper compiled rebuild and the time loop (this process loaded them from the cache:
    # the helper built advance's signature, with the kernels as function pointers, as this
    # process does), this process compiled the force kernels
    assert int(rebuild_hits) >= 1 and int(rebuild_misses) == 0
    assert int(advance_hits) >= 1 and int(advance_misses) == 0
    assert int(forces_misses) >= 1
    # the second run finds everything cached and starts no helper
    cold, rebuild_hits, _, forces_misses, _, advance_hits, _ = _run(tmp_path / "cache")
    assert cold == "False" and int(forces_misses) == 0
    assert int(advance_hits) >= 1  # the time loop came from the cache


def test_one_blas_thread_unless_the_user_says_otherwise():
    """cratersim/__init__.py: one BLAS thread (a spinning BLAS pool takes a core from the numba
    threads), set only where the environment has no setting of its own."""
    code = "import cratersim, os; print(os.environ['OPENBLAS_NUM_THREADS'])"
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "1"
    out = subprocess.run([sys.executable, "-c", code], env=dict(env, OPENBLAS_NUM_THREADS="3"),
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "3"


def test_time_loop_compiles_without_numbas_experimental_notice(tmp_path):
    """kernels.advance takes its kernels as first-class function pointers, which numba flags as
    experimental on every compile (on every MPI rank with a cold cache): precompile silences
    that notice."""
    import pickle

    import numpy as np
    from helpers.scenes import make_deck, make_simulation, cloud
    from cratersim.kernels import precompile
    pos, rad, vel, omg = cloud(2, 1e-3, 0.1, 0.97, 0.2, 3, centre=(0.005, 0.005, 0.005))
    deck = make_deck(radius=1e-3, count=len(rad), box=(0.01, 0.01, 0.02), restitution=0.5, friction=0.5,
                     walls=True, g=9.8, radius_spread=0.1)
    sim = make_simulation(deck, pos, rad, vel=vel, omg=omg)
    arrays = precompile._arrays(sim._args(sim.state))
    tiny = {k: np.zeros((1,) * v.ndim, v.dtype) for k, v in arrays.items()}
    code = ("import pickle, sys; from cratersim.kernels import precompile as P; "
            "P._compile(['advance'], pickle.loads(sys.stdin.buffer.read()))")
    e = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONWARNINGS="default")
    r = subprocess.run([sys.executable, "-c", code], input=pickle.dumps(tiny), capture_output=True, env=e,
                       timeout=600)
    err = r.stderr.decode()
    assert r.returncode == 0, err
    assert "NumbaExperimentalFeatureWarning" not in err, err


def test_python_copy_of_a_kernel_without_a_python_wrapper():
    """precompile.python_kernel: the kernels that only the time loop calls (by pointer) have no
    Python wrapper; benchmarks call a copy with one, which must compute what the kernel does: a
    kick and drift of velocity Verlet (v += dt/2 F/m, then x += dt v) and the largest squared
    displacement it returns.  A kernel with a wrapper comes back as itself.  The copy is cached,
    in an index file of its own: numba keys its cache by the function's name and signature, so a
    copy under the kernel's name would overwrite the kernel's entries (and load a wrapper-less
    one)."""
    import numpy as np
    from cratersim import kernels as K
    from cratersim.kernels import precompile
    assert precompile.python_kernel("advance") is K.advance
    assert K.integrate.targetoptions.get("no_cpython_wrapper")
    assert K.rebuild.targetoptions.get("no_cpython_wrapper")
    integrate = precompile.python_kernel("integrate")
    assert integrate is not K.integrate and precompile.python_kernel("integrate") is integrate
    for name in ("integrate", "rebuild"):
        copy, kern = precompile.python_kernel(name)._cache, getattr(K, name)._cache
        assert type(copy).__name__ == "FunctionCache", type(copy)
        assert copy._cache_file._index_name != kern._cache_file._index_name
    rng = np.random.default_rng(1)
    n, dt = 7, 1e-3
    pos, vel, omg, frc, trq, xref = (rng.normal(size=(n, 3)) for _ in range(6))
    invm, invI = rng.uniform(1, 2, n), rng.uniform(1, 2, n)
    dv, dw, acc = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    wslot, fdw, tdw, disp2 = np.full(n, -1, np.int32), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(n)
    v0, x0, w0 = vel.copy(), pos.copy(), omg.copy()
    fp_, ip = np.zeros(K.NFP), np.zeros(K.NIP, np.int64)  # (no periodic axis)
    m = integrate(K.KICK_DRIFT, pos, vel, omg, dv, dw, frc, trq, invm, invI, xref, dt, True, False, wslot, fdw,
                  tdw, acc, disp2, fp_, ip)
    v1 = v0 + 0.5 * dt * invm[:, None] * frc
    assert np.allclose(vel, v1, rtol=1e-14, atol=0)
    assert np.allclose(omg, w0 + 0.5 * dt * invI[:, None] * trq, rtol=1e-14, atol=0)
    assert np.allclose(pos, x0 + dt * v1, rtol=1e-14, atol=0)
    assert np.isclose(m, ((pos - xref) ** 2).sum(axis=1).max(), rtol=1e-14)
