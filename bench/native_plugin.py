"""Measurements of the native ``pammorph.pam`` plugin (issue 11); they assert nothing.

Run: ``python -m bench.native_plugin`` (about a minute on 2 cores). Prints

* the largest relative pressure difference plugin vs the reference coupling (tests/reference_coupling.py) for each case of
  ``tests/test_native_pam.py`` (the tests assert <= 1e-9),
* the fill pressure against the time step for Euler, implicitfast and RK4 and the fitted order,
* the per-step cost of the SPTA with the plugin (fv13, 3 in tube, spring plugin) against the same
  MJCF with MuJoCo's ``cylinder`` on the PAM tendon (spring a constant motor), single
  ``mj_step(nstep=N)`` and ``mujoco.batch.Batch`` N = 64; best of several repeats (the machine
  is shared): ``bench.run.spta_costs``, the measurement of ``make bench`` section (a).
"""

from __future__ import annotations

import sys
import tempfile

import numpy as np


def equality():
    sys.path.insert(0, "tests")
    import test_native_pam as t
    tables = tempfile.mkdtemp()
    rows = []
    for name in sorted(t.CASES):
        valve, duration, tb, over, p0 = t.CASES[name]
        ref, got, xr, xg = t.spta_case(tables, valve, duration, tube=tb, params=t.case_params(over), p0=p0)
        rows.append((name, t.rel_err(ref, got), float(np.max(np.abs(xg - xr)))))
    return rows


def convergence():
    sys.path.insert(0, "tests")
    import test_native_pam as t
    tables = tempfile.mkdtemp()
    dts = [1e-4, 5e-5, 2.5e-5, 1.25e-5, 6.25e-6]
    out = {}
    for name, integ in t.INTEGRATORS.items():
        out[name] = np.array([t._fill_at(integ, dt, tables)[0] for dt in dts])
    return dts, out


def main():
    print("plugin vs reference coupling: max relative pressure error, max |dx| (m)")
    for name, e, dx in equality():
        print(f"  {name:36s} {e:9.2e} {dx:9.2e}")
    dts, out = convergence()
    lim = np.mean([2 * r[-1] - r[-2] for r in out.values()])
    print(f"fill at 20 ms, 2 V: pressure vs dt {dts} (common Richardson limit {lim:.3f} Pa)")
    for name, r in out.items():
        err = np.abs(r - lim)
        print(f"  {name:12s} p = {np.array2string(r, precision=2)}  orders {np.array2string(np.log2(err[:-1] / err[1:]), precision=2)}")
    from bench.run import spta_costs   # the one measurement of the step cost (bench/run.py section a)
    print("step cost, SPTA, 3 in fv13 tube (best of repeats):")
    for k, v in spta_costs().items():
        print(f"  {k:24s} {v:8.3f}")


if __name__ == "__main__":
    main()
