"""Experiment ``cell-design``: a multi-objective design optimisation of the morphing cell (thesis §1.3.3, §3.3-3.4).

The thesis designed its cell by hand, one candidate at a time. Here NSGA-II (pymoo) searches the
design variables of ``data/design.toml`` (x-frame start angle and bay length, PAM active length,
diameter and braid angle, stringer diameter, Skin #1/#2, tube length), each a set of model
parameters ``model.FILE.SECTION.KEY`` applied to the reduced one-tendon cell.

One candidate (:func:`evaluate`), with its overrides applied to the data files:

* objectives (minimised): ``supply_kpa_for_100pct``, the least PAM pressure (gauge) whose
  available force at 100 % strain meets the skin (closed form: Eq. 1 x PAM table x efficiency
  = skin budget, :func:`pammorph_mj.models.cell.available_force_n`); ``air_g_per_cycle``, the air
  drawn from the supply in one 1 Hz full cycle (valve square wave 0 V / 10 V, the positive part
  of the valve flow integrated over the last cycle); ``tracking_rms_strain``, the 1 Hz span
  tracking error of cell-dynamic's reference with the candidate's own Ziegler-Nichols PID (the
  ultimate gain found by a batch of P-only runs in one ``mujoco.batch``);
* constraints (``g <= 0`` feasible): the PAM contraction at 100 % strain within the PAM table,
  100 % reachable within the table's pressures, the PAM fits the pin-to-pin span with its end
  fittings, centre deflection of the skin sample <= 2.5 mm at 9.58 kPa at every test strain
  (:func:`pammorph_mj.models.skin_sample.static_deflection`), adhesive safety factor >= 2
  (:mod:`pammorph_mj.physics.skin.budget`), and no PAM state outside its table in the runs.

Candidates are evaluated serially, on a local process pool (``workers``) or on a Dask cluster
(``scheduler``); every evaluation is a JSON file in ``cache_dir`` keyed by the design, the
evaluation settings and the code version, so an interrupted study resumes where it stopped and
the same seed gives the same Pareto set whichever executor ran it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from pammorph_mj import control as ctl
from pammorph_mj import experiments
from pammorph_mj.core import overrides, resources, scheduler, units
from pammorph_mj.core.errors import ParameterError, SimulationDiverged
from pammorph_mj.core.inputs import Num, Parameters, Str
from pammorph_mj.core.validation import load_toml
from pammorph_mj.models import cell, skin_sample
from pammorph_mj.output import outcome
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.output.rundir import write_atomic
from pammorph_mj.physics.skin import budget, load_skin
from pammorph_mj.sim import loop
from pammorph_mj.sim.cell import CellSimulation

OBJECTIVES = ("supply_kpa_for_100pct", "air_g_per_cycle", "tracking_rms_strain")
CONSTRAINTS = ("g_contraction", "g_reach_100pct", "g_pam_fit_in", "g_deflection_mm", "g_adhesive_sf", "g_table")
THESIS = "thesis"


# --------------------------------------------------------------------------------------------
# The design space (data/design.toml)
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Variable:
    name: str
    keys: tuple[str, ...] = ()
    lo: float = 0.0
    hi: float = 1.0
    follow: tuple[tuple[str, float], ...] = ()
    choices: tuple[str, ...] = ()
    copy: tuple[str, ...] = ()
    target: str = ""

    @property
    def categorical(self) -> bool:
        return bool(self.choices)


@dataclasses.dataclass(frozen=True)
class DesignSpace:
    variables: tuple[Variable, ...]
    deflection_strains: tuple[float, ...]
    min_adhesive_safety_factor: float
    end_fitting_in: float
    supply_margin_kpa: float
    cycles: int
    sample_hz: float
    n_gains: int
    refine: int
    relative_step: float
    skin: str = cell.DEFAULT_SKIN

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variables)


def load_design() -> DesignSpace:
    """``data/design.toml``, checked: each key a model parameter, bounds ordered."""
    path = resources.package_data("design.toml")
    doc = load_toml(path)
    out = []
    for name, v in doc.get("variables", {}).items():
        if "choices" in v:
            var = Variable(name, choices=tuple(v["choices"]), copy=tuple(v["copy"]), target=v["target"])
        else:
            var = Variable(name, tuple(v["keys"]), float(v["lo"]), float(v["hi"]),
                           tuple((k, float(x)) for k, x in v.get("follow", {}).items()))
            if not var.lo < var.hi:
                raise ParameterError(f"{path.name} [variables.{name}]: lo={var.lo} must be below hi={var.hi}")
        out.append(var)
    c, e = doc["constraints"], _evaluation(doc.get("evaluation"), path.name)
    return DesignSpace(tuple(out), tuple(float(s) for s in c["deflection_strains"]),
                       float(c["min_adhesive_safety_factor"]), float(c["end_fitting_in"]),
                       float(e["supply_margin_kpa"]), int(e["cycles"]), float(e["sample_hz"]),
                       int(e["n_gains"]), int(e["refine"]), float(e["relative_step"]), str(e["skin"]))


# design.toml [evaluation]: each key's allowed values (checked before any candidate is evaluated)
EVALUATION_SPECS = {
    "supply_margin_kpa": Num(0.0, 500.0, unit="kPa"),
    "cycles": Num(1, 100, integer=True),               # at least the one evaluated cycle
    "sample_hz": Num(1.0, 1e5, unit="Hz"),
    "n_gains": Num(2, 200, integer=True),              # a bracket needs two gains
    "refine": Num(0, 10, integer=True),
    "relative_step": Num(0.0, 0.5, lo_open=True),      # a central difference needs a step
    "skin": Str(cell.SKIN_MODELS),                   # the cell of the runs
}


def _evaluation(table, file_name: str) -> dict:
    """design.toml [evaluation], every key checked; an overridden key's refusal names ``--set``."""
    if not isinstance(table, Mapping):
        raise ParameterError(f"{file_name}: [evaluation] is missing or not a table")
    unknown = sorted(set(table) - set(EVALUATION_SPECS))
    missing = sorted(set(EVALUATION_SPECS) - set(table))
    if unknown or missing:
        raise ParameterError(f"{file_name} [evaluation]: {'unknown' if unknown else 'missing'} key "
                             f"{(unknown or missing)[0]!r}; keys: {', '.join(EVALUATION_SPECS)}")
    given = overrides.active()
    out = {}
    for key, spec in EVALUATION_SPECS.items():
        name = f"{overrides.PREFIX}design.evaluation.{key}"
        where = f"--set {name} ({file_name} [evaluation])" if name in given else f"{file_name} [evaluation]"
        out[key] = spec.check(table[key], key, where)
    return out


def thesis_design(space: DesignSpace) -> dict[str, Any]:
    """The design the data files describe (no overrides): each variable's current value."""
    files = overrides.model_files()
    out = {}
    for var in space.variables:
        if var.categorical:
            stem, *path = var.target[len(overrides.PREFIX):].split(".")
            node = load_toml(files[stem])
            for part in path:
                node = node[part]
            skins = load_toml(files["skins"])["skin"]
            samples = [n for n in skins if n != path[-1]]      # every sample, not only the study's choices
            match = [c for c in samples if all(skins[c][k] == node[k] for k in var.copy)]
            if not match:
                raise ParameterError(f"{var.target}: the thesis cell skin matches no sample of skins.toml on {list(var.copy)}")
            out[var.name] = match[-1]
        else:
            stem, *path = var.keys[0][len(overrides.PREFIX):].split(".")
            node = load_toml(files[stem])
            for part in path:
                node = node[part]
            out[var.name] = float(node)
    return out


def design_overrides(space: DesignSpace, design: Mapping[str, Any]) -> dict[str, Any]:
    """The model parameters of one design (``model.*`` keys)."""
    out: dict[str, Any] = {}
    skins = None
    for var in space.variables:
        value = design[var.name]
        if var.categorical:
            if skins is None:
                skins = load_toml(overrides.model_files()["skins"])["skin"]
            if value not in skins:
                raise ParameterError(f"design variable {var.name}={value!r} is not a sample of skins.toml: {list(skins)}")
            for key in var.copy:
                out[f"{var.target}.{key}"] = skins[value][key]
        else:
            for key in var.keys:
                out[key] = float(value)
            for key, offset in var.follow:
                out[key] = float(value) + offset
    return out


def decode(space: DesignSpace, x: Sequence[float]) -> dict[str, Any]:
    """A design from the optimiser's vector: reals as they are, a categorical from [0, n) by floor."""
    out = {}
    for var, xi in zip(space.variables, x):
        if var.categorical:
            out[var.name] = var.choices[min(int(math.floor(float(xi))), len(var.choices) - 1)]
        else:
            out[var.name] = float(xi)
    return out


def bounds(space: DesignSpace) -> tuple[np.ndarray, np.ndarray]:
    lo = [0.0 if v.categorical else v.lo for v in space.variables]
    hi = [float(len(v.choices)) - 1e-9 if v.categorical else v.hi for v in space.variables]
    return np.array(lo), np.array(hi)


# --------------------------------------------------------------------------------------------
# One candidate
# --------------------------------------------------------------------------------------------

def supply_for_full_strain_pa(prm: cell.CellParams, table) -> tuple[float, float]:
    """(least absolute pressure whose available force at 100 % strain meets the skin, shortfall):
    bisection on p over the table's pressures; the shortfall (N) at the top is > 0 when 100 % is
    out of reach (the pressure returned is then the table's top)."""
    law = cell.skin_law(prm)
    x = np.array([law.active_length_m])
    need = float(law.force_n(x)[0])
    p_hi = float(table.p_pa[-1])
    avail = lambda p: float(cell.available_force_n(prm, table, p, x)[0])
    if avail(p_hi) < need:
        return p_hi, need - avail(p_hi)
    lo = max(float(table.p_pa[0]), units.kpa_gauge_to_pa(0.0))
    hi = p_hi
    if avail(lo) >= need:
        return lo, 0.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if avail(mid) >= need:
            hi = mid
        else:
            lo = mid
    return hi, 0.0


def _table_limits(table) -> tuple[float, float, float]:
    """(eps_max, p_min_pa, p_max_pa) of a PAM table."""
    return float(table.eps[-1]), float(table.p_pa[0]), float(table.p_pa[-1])


def static_checks(space: DesignSpace, prm: cell.CellParams, table) -> dict[str, float]:
    """The closed-form figures and constraints of the current (overridden) model."""
    law = cell.skin_law(prm)
    g = prm.xframe.geometry
    eps_max, _, p_max = _table_limits(table)
    _, eps = cell._kinematics(prm, np.array([law.active_length_m]))
    eps100 = float(eps[0])
    p100, short = supply_for_full_strain_pa(prm, table)
    span_in = float(units.m_to_in(g.actuator_length_start_m))
    pam_in = float(units.m_to_in(prm.xframe.pam.active_length_m))
    # skin: the cell skin's bond at 100 %, and the chosen sample's centre deflection
    skin = load_skin(prm.skin.name)
    n_bond = budget.bond_force_per_width_n_per_m(skin, 1.0, prm.skin.transverse)
    sf = float(budget.adhesive_safety_factor(n_bond, skin.bond_depth_m, skin.adhesive.first_tear_pa))
    return {"eps_at_100pct": eps100, "eps_table_max": eps_max, "p100_pa": p100, "shortfall_n": short,
            "pin_span_in": span_in, "pam_active_length_in": pam_in, "adhesive_safety_factor": sf,
            "p_table_max_pa": p_max, "skin_force_100pct_n": float(law.force_n(np.array([law.active_length_m]))[0])}


def centre_deflection_mm(space: DesignSpace, sample: str, load_kpa: float) -> float:
    """Largest centre-rib deflection of the ``sample`` skin (152 mm, mujoco.toml's stringers) at
    ``load_kpa`` over the study's strains, mm."""
    data = skin_sample.load_model_data()
    skin = load_skin(sample)
    worst = 0.0
    for strain in space.deflection_strains:
        lay = skin_sample.layout(skin, strain, data.mesh)
        w, ribs, _ = skin_sample.static_deflection(lay, load_kpa * 1e3, data.fixture.stringer_ends)
        worst = max(worst, float(skin_sample.measures(lay, w, ribs)[0]) * 1e3)
    return worst


class _Switch:
    """Controller ``first`` up to ``switch_s`` of control time, then ``second`` (N loops)."""

    def __init__(self, first, second, switch_s):
        self.first, self.second, self.switch_s, self.pid, self._k = first, second, float(switch_s), first.pid, 0

    def step(self, reference_m, measurement_m):
        self._k += 1
        active = self.first if (self._k - 1) * self.pid.dt_s < self.switch_s - 1e-12 else self.second
        return active.step(reference_m, measurement_m)


def _batch(sim, n):
    import mujoco
    b = mujoco.batch.Batch(sim.model, n, nthread=1)
    b.reset(keyframe=sim.home_key)
    ctrl = b.bind("ctrl")
    ctrl[:, sim.line.supply_actuator] = sim.pneumatic_params.valve.neutral_v
    b.forward()
    return b


def ultimate_gain_batch(sim, prm: cell.CellParams, n_gains: int, refine: int) -> dict:
    """Ku, Tu of the mid-stroke P loop (cell.toml [control]): ``n_gains`` gains in one batch,
    spaced geometrically over the bracket, then ``refine`` batches between the two gains that
    bracket the onset of a sustained oscillation (swing >= ``zn_sustained_p2p_strain`` in the
    last third of the window, at that gain and every higher one). Returns ku_v_m (the lowest
    oscillating gain of the last batch), tu_s, onset ("found", "below", "above")."""
    c = prm.control
    dt = prm.pneumatics.control_dt_s
    a_len = sim.law.active_length_m
    ts = c.zn_hold_s

    def swings(kps):
        n = len(kps)
        hold = ctl.DisplacementController(ctl.PIDParams(kp=c.zn_hold_kp_v_m, ki=c.zn_hold_ki_v_m_s, kd=0.0, dt_s=dt), n=n)
        p_only = ctl.DisplacementController(ctl.PIDParams(kp=np.asarray(kps, float), ki=0.0, kd=0.0, dt_s=dt), n=n)
        ref = lambda t: np.full(n, (c.zn_mid_strain + (c.zn_step_strain if t >= ts else 0.0)) * a_len)
        hs = loop.run_batch(sim, _batch(sim, n), ts + c.zn_window_s, controller=_Switch(hold, p_only, ts),
                            reference=ref, record_every=2)
        out = []
        for h in hs:
            last = h.time_s >= ts + c.zn_window_s * 2.0 / 3.0
            p2p = float(np.ptp(h.extension_m[last])) / a_len
            osc = ctl.measure_oscillation(h.time_s, h.extension_m, discard_s=ts + c.zn_window_s / 3.0)
            out.append((p2p, float(osc.period_s)))
        return out

    kps = np.geomspace(c.kp_lo_v_m, c.kp_hi_v_m, n_gains)
    res = swings(kps)
    for it in range(refine + 1):
        # the onset: the smallest gain above which every gain keeps oscillating (a slow step
        # response at the lowest gains can also swing in the judged window, without any cycle)
        osc = [p >= c.zn_sustained_p2p_strain for p, _ in res]
        if not osc[-1]:
            return {"ku_v_m": float(kps[-1]), "tu_s": float("nan"), "onset": "above"}
        quiet = [i for i, o in enumerate(osc) if not o]
        k = quiet[-1] + 1 if quiet else 0
        if k == 0:
            return {"ku_v_m": float(kps[0]), "tu_s": res[0][1], "onset": "below"}
        if it == refine:
            return {"ku_v_m": float(kps[k]), "tu_s": res[k][1], "onset": "found"}
        kps = np.geomspace(kps[k - 1], kps[k], n_gains + 1)[1:]   # up to the oscillating gain itself
        res = swings(kps)


def air_and_tracking(space: DesignSpace, prm: cell.CellParams, supply_pa: float, reference: dict) -> dict:
    """The 1 Hz open-loop cycle (air drawn from the supply) and the closed-loop tracking error."""
    sim = CellSimulation(prm, supply_pa, skin=space.skin)   # unloaded (design.toml [evaluation] skin)
    f = float(reference["freq_hz"])
    dur = space.cycles / f
    every = max(1, int(round(1.0 / (space.sample_hz * sim.dt))))
    h = sim.run(dur, lambda t: 0.0 if (t * f) % 1.0 < 0.5 else sim.pneumatic_params.valve.signal_max_v,
                record_every=1)
    last = h.time_s >= dur - 1.0 / f - 1e-12
    mdot = np.maximum(h.mdot_valve_kg_s[last], 0.0)
    air_kg = float(np.sum(mdot) * sim.dt)
    u = ultimate_gain_batch(sim, prm, space.n_gains, space.refine)
    dt = prm.pneumatics.control_dt_s
    if u["onset"] == "above" or not math.isfinite(u["tu_s"]):
        pid, sensor = ctl.PIDParams(kp=u["ku_v_m"] * 0.5, ki=0.0, kd=0.0, dt_s=dt), None   # P-only, half the bracket top
        tuning = "p_only_no_onset"
    else:
        pid, sensor = cell.tuned_pid(prm, u["ku_v_m"], u["tu_s"])
        tuning = "zn" if u["onset"] == "found" else "zn_onset_below_bracket"
    lo, hi = float(reference["ref_min_strain"]), float(reference["ref_max_strain"])
    ref = lambda t: lo + (hi - lo) * 0.5 * (1.0 - np.cos(2.0 * np.pi * f * t))
    sim.reset()
    ht = sim.run(dur, controller=ctl.DisplacementController(pid, sensor), reference=ref, record_every=every)
    tail = ht.tail(dur - 1.0 / f)
    err = tail.strain - tail.reference_strain
    return {"air_g_per_cycle": 1e3 * air_kg, "tracking_rms_strain": float(np.sqrt(np.mean(err ** 2))),
            "ku_v_m": u["ku_v_m"], "tu_s": u["tu_s"], "tuning": tuning}


def evaluate(design: Mapping[str, Any], space: DesignSpace | None = None, reference: Mapping | None = None) -> dict:
    """Objectives and constraints of one design (plain data; never raises for a bad design)."""
    space = space or load_design()
    reference = dict(reference or cell_dynamic_reference())
    record: dict[str, Any] = {"design": dict(design)}
    try:
        with overrides.applied(design_overrides(space, design)):
            prm = cell.load_params()
            table = cell.pam_table()
    except ParameterError as exc:   # the model refuses the design itself (a PAM longer than its span)
        record.update(objectives={o: math.nan for o in OBJECTIVES}, constraints={c: 1.0 for c in CONSTRAINTS},
                      extra={"failure": " ".join(str(exc).split())}, feasible=False)
        return record
    with overrides.applied(design_overrides(space, design)):
        s = static_checks(space, prm, table)
        sample = design.get("skin", "skin2")
        defl = centre_deflection_mm(space, sample, prm.load.pressure_kpa)
        cons = {
            "g_contraction": s["eps_at_100pct"] - s["eps_table_max"],
            "g_reach_100pct": s["shortfall_n"] / s["skin_force_100pct_n"],
            "g_pam_fit_in": s["pam_active_length_in"] + 2.0 * space.end_fitting_in - s["pin_span_in"],
            "g_deflection_mm": defl - prm.load.deflection_mm,
            "g_adhesive_sf": space.min_adhesive_safety_factor - s["adhesive_safety_factor"],
            "g_table": 0.0,
        }
        p100_kpa = float(units.pa_to_kpa_gauge(s["p100_pa"]))
        obj = {"supply_kpa_for_100pct": p100_kpa, "air_g_per_cycle": math.nan, "tracking_rms_strain": math.nan}
        extra = {"centre_deflection_mm": defl, "adhesive_safety_factor": s["adhesive_safety_factor"],
                 "eps_at_100pct": s["eps_at_100pct"]}
        if cons["g_contraction"] <= 0 and cons["g_reach_100pct"] <= 0:
            supply = min(s["p100_pa"] + 1e3 * space.supply_margin_kpa, s["p_table_max_pa"])
            extra["supply_kpa"] = float(units.pa_to_kpa_gauge(supply))
            try:
                dyn = air_and_tracking(space, prm, supply, reference)
                obj["air_g_per_cycle"] = dyn.pop("air_g_per_cycle")
                obj["tracking_rms_strain"] = dyn.pop("tracking_rms_strain")
                extra.update(dyn)
            except SimulationDiverged as exc:
                cons["g_table"] = 1.0
                extra["failure"] = " ".join(str(exc.reason).split())
        else:
            cons["g_table"] = 1.0    # not simulated: 100 % is outside the PAM table
            extra["failure"] = "100 % strain outside the PAM table's contraction or pressure range"
    record.update(objectives=obj, constraints=cons, extra=extra)
    record["feasible"] = bool(all(v <= 0.0 for v in cons.values()) and all(math.isfinite(v) for v in obj.values()))
    return record


def cell_dynamic_reference() -> dict:
    """cell-dynamic's 1 Hz span reference (its definition is the one source of these numbers)."""
    p = experiments.get("cell-dynamic").parameter_set()
    return {"freq_hz": p.freq_hz, "ref_min_strain": p.ref_min_strain, "ref_max_strain": p.ref_max_strain}


# --------------------------------------------------------------------------------------------
# Executors and the evaluation cache
# --------------------------------------------------------------------------------------------

def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def record_digest(record: Mapping[str, Any]) -> str:
    """The digest of a cache record: sha256 of its canonical JSON without the digest itself
    (NaN written as JSON's NaN, as ``json.dumps`` writes the record)."""
    blob = json.dumps({k: v for k, v in record.items() if k != "digest"}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()


def _task(design: dict, settings: dict) -> dict:
    """One evaluation in whichever process the executor chose (plain data in, plain data out)."""
    os.environ.setdefault("MUJOCO_GL", "disable")
    t0 = time.perf_counter()
    with overrides.applied(settings.get("model", {})):
        rec = evaluate(design, load_design(), settings["reference"])
    rec["wall_time_s"] = time.perf_counter() - t0
    return rec


def _new_pool(workers: int):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx)


class Evaluator:
    """Evaluates lists of designs serially, on a process pool or a Dask cluster, through a cache.

    Args:
      settings: what an evaluation depends on besides the design (model overrides, reference).
      cache_dir: one JSON file per evaluation (None: no cache).
      workers: process pool size (0 or 1: serial, unless ``scheduler``).
      scheduler: a Dask scheduler address, a ``distributed.Client`` or a cluster object.
    """

    def __init__(self, settings: dict, cache_dir: Path | None, workers: int = 0, scheduler=None):
        self.settings, self.workers, self.scheduler = settings, int(workers), scheduler
        self.cache_dir = Path(cache_dir) if cache_dir else None
        self.n_computed = self.n_reused = 0
        self.version = resources.code_version()
        self._client = None
        self._pool = None

    def _key(self, design) -> str:
        blob = _canonical({"design": design, "settings": self.settings, "code": self.version})
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def _read(self, key):
        """A stored evaluation, or None if absent, unreadable, for another key, or edited (its
        digest, a hash of the rest of the record, no longer matches)."""
        if self.cache_dir is None:
            return None
        try:
            rec = json.loads((self.cache_dir / f"{key}.json").read_text())
        except (OSError, ValueError):
            return None
        if not isinstance(rec, dict) or rec.get("key") != key or rec.get("digest") != record_digest(rec):
            return None
        return {k: v for k, v in rec.items() if k != "digest"}

    def _write(self, key, rec):
        if self.cache_dir is None:
            return
        self.cache_dir.mkdir(parents=True, exist_ok=True)
        rec = {**rec, "key": key}
        rec["digest"] = record_digest(rec)
        write_atomic(self.cache_dir / f"{key}.json", (json.dumps(rec, sort_keys=True) + "\n").encode())

    def __call__(self, designs: Sequence[dict]) -> list[dict]:
        keys = [self._key(d) for d in designs]
        out: dict[str, dict] = {}
        todo = {}
        for k, d in zip(keys, designs):
            if k in out or k in todo:
                continue
            rec = self._read(k)
            if rec is not None:
                out[k] = rec
                self.n_reused += 1
            else:
                todo[k] = d
        for k, rec in zip(todo, self._map(list(todo.values()))):
            self._write(k, rec)
            out[k] = {**rec, "key": k}
            self.n_computed += 1
        return [out[k] for k in keys]

    def _map(self, designs):
        if not designs:
            return []
        if self.scheduler is not None:
            import distributed
            if self._client is None:
                if isinstance(self.scheduler, distributed.Client):
                    self._client = self.scheduler
                else:
                    addr = getattr(self.scheduler, "scheduler_address", self.scheduler)
                    self._client = distributed.Client(addr, timeout=10)
            futs = self._client.map(_task, designs, [self.settings] * len(designs), pure=False)
            return self._client.gather(futs)
        if self.workers > 1:
            if self._pool is None:
                self._pool = _new_pool(self.workers)
            return list(self._pool.map(_task, designs, [self.settings] * len(designs)))
        return [_task(d, self.settings) for d in designs]

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._client is not None and self._client is not self.scheduler:
            self._client.close()
        self._client = None


# --------------------------------------------------------------------------------------------
# Pareto set, optimiser, sensitivity
# --------------------------------------------------------------------------------------------

def non_dominated(F: np.ndarray) -> np.ndarray:
    """Mask of the rows of F (n x m, minimised) that no other row dominates (duplicates kept once)."""
    F = np.asarray(F, float)
    keep = np.ones(len(F), bool)
    for i in range(len(F)):
        others = np.delete(np.arange(len(F)), i)
        dom = np.all(F[others] <= F[i], axis=1) & np.any(F[others] < F[i], axis=1)
        same_before = np.all(F[:i] == F[i], axis=1) if i else np.zeros(0, bool)
        keep[i] = not dom.any() and not same_before.any()
    return keep


def optimise(space: DesignSpace, evaluator: Evaluator, pop_size: int, n_gen: int, seed: int) -> list[dict]:
    """NSGA-II (pymoo) over the design space, ask/tell with ``evaluator``; returns every
    evaluation in the order asked (duplicates asked again are served from the cache)."""
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.evaluator import Evaluator as PymooEvaluator
    from pymoo.core.problem import Problem
    from pymoo.problems.static import StaticProblem
    xl, xu = bounds(space)
    problem = Problem(n_var=len(xl), n_obj=len(OBJECTIVES), n_ieq_constr=len(CONSTRAINTS), xl=xl, xu=xu)
    algo = NSGA2(pop_size=pop_size, eliminate_duplicates=True)
    algo.setup(problem, termination=("n_gen", n_gen), seed=seed, verbose=False)
    history = []
    while algo.has_next():
        pop = algo.ask()
        designs = [decode(space, x) for x in pop.get("X")]
        recs = evaluator(designs)
        history.extend(recs)
        F = np.array([[_penalised(r, o) for o in OBJECTIVES] for r in recs])
        G = np.array([[r["constraints"][c] for c in CONSTRAINTS] for r in recs])
        PymooEvaluator().eval(StaticProblem(problem, F=F, G=G), pop)
        algo.tell(infills=pop)
    return history


def _penalised(rec: dict, name: str) -> float:
    """An objective for the optimiser: a design that was not simulated gets a large finite value
    (its constraints already rank it below every feasible design)."""
    v = rec["objectives"][name]
    return float(v) if math.isfinite(v) else 1e9


SENSITIVITY_FIGURES = OBJECTIVES + ("centre_deflection_mm", "adhesive_safety_factor")


def _figures(rec: dict) -> dict[str, float]:
    """The objectives and the two skin figures the constraints bound (nan where not computed)."""
    ex = rec.get("extra", {})
    return {**rec["objectives"], **{k: float(ex.get(k, math.nan)) for k in SENSITIVITY_FIGURES[3:]}}


def sensitivity(space: DesignSpace, evaluator: Evaluator, base: dict, base_rec: dict) -> list[dict]:
    """Normalised local sensitivities d ln f / d ln x at ``base`` (central differences, relative
    step ``space.relative_step``); for the categorical, the relative change of f on switching."""
    rows = []
    asks, meta = [], []
    for var in space.variables:
        if var.categorical:
            for choice in var.choices:
                if choice != base[var.name]:
                    asks.append({**base, var.name: choice})
                    meta.append((var.name, "switch", choice))
        else:
            x0 = float(base[var.name])
            h = space.relative_step * x0
            for sign in (-1, 1):
                asks.append({**base, var.name: x0 + sign * h})
                meta.append((var.name, sign, h))
    recs = evaluator(asks)
    f0 = _figures(base_rec)
    by_var: dict[str, dict] = {}
    for (name, kind, h), rec in zip(meta, recs):
        by_var.setdefault(name, {})[kind] = (rec, h)
    for var in space.variables:
        d = by_var[var.name]
        row = {"variable": var.name, "base_value": str(base[var.name])}
        for o in SENSITIVITY_FIGURES:
            if var.categorical:
                (rec, choice), = d.values()
                row[o] = (_figures(rec)[o] - f0[o]) / f0[o] if f0[o] else math.nan
                row["step"] = f"-> {choice}"
            else:
                (rm, h), (rp, _) = d[-1], d[1]
                x0 = float(base[var.name])
                row[o] = (_figures(rp)[o] - _figures(rm)[o]) / (2 * h) * x0 / f0[o] if f0[o] else math.nan
                row["step"] = f"+/- {100 * space.relative_step:g} %"
        rows.append(row)
    return rows


# --------------------------------------------------------------------------------------------
# The experiment
# --------------------------------------------------------------------------------------------

def _scheduler(value: str):
    return None if value in ("", "none") else value


CONNECT_TIMEOUT_S = 10.0      # a Dask scheduler must answer within this (as the sweep's default)
TYPICAL_EVALUATION_S = 5.0    # rough wall time of one evaluation on one core, for the size refusal only


def n_evaluations(space: DesignSpace, params: Parameters) -> int:
    """The most evaluations a study asks for: the thesis design, NSGA-II's pop_size per
    generation, and the sensitivity's two steps per real variable and one per other choice."""
    sens = sum(len(v.choices) - 1 if v.categorical else 2 for v in space.variables) if params.sensitivity else 0
    return 1 + int(params.pop_size) * int(params.n_gen) + sens


def _check_size(space: DesignSpace, params: Parameters) -> None:
    """A study of more than ``max_evaluations`` evaluations is refused before any is computed
    (``--yes`` or ``max_evaluations = 0`` lifts the limit)."""
    limit = int(params.max_evaluations)
    n = n_evaluations(space, params)
    if limit and n > limit:
        lanes = max(1, int(params.workers))
        hours = TYPICAL_EVALUATION_S * n / lanes / 3600.0
        raise ParameterError(f"cell-design: {n} evaluations (pop_size {params.pop_size} x n_gen {params.n_gen} "
                             f"+ thesis design + sensitivity), roughly {hours:.1f} h; more than max_evaluations="
                             f"{limit}: add --yes to run it")


def _cache_folder(value: str) -> Path | None:
    """``cache_dir``, created and proven writable (a probe file) before any evaluation."""
    if value in ("", "none"):
        return None
    folder = Path(value)
    probe = folder / f".write-probe-{os.getpid()}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ParameterError(f"cell-design cache_dir={value!r}: cannot write there ({exc.strerror or exc}); "
                             "give a writable folder or \"none\"") from None
    return folder


def _connect(value: str):
    """``scheduler``: None, or a client of the Dask scheduler, connected within
    :data:`CONNECT_TIMEOUT_S` (one line and exit 2 otherwise, as the sweep)."""
    addr = _scheduler(value)
    if addr is None:
        return None
    return scheduler.connect(addr, CONNECT_TIMEOUT_S, "--scheduler")


def run(params: Parameters, quick: bool) -> ExperimentResult:
    space = load_design()
    _check_size(space, params)
    cache = _cache_folder(params.cache_dir)
    reference = cell_dynamic_reference()
    settings = {"reference": reference, "model": overrides.active(),
                "space": dataclasses.asdict(space)}
    client = _connect(params.scheduler)
    ev = Evaluator(settings, cache, int(params.workers), client)
    t0 = time.perf_counter()
    try:
        base = thesis_design(space)
        base_rec = ev([base])[0]
        history = optimise(space, ev, int(params.pop_size), int(params.n_gen), int(params.seed))
        sens = sensitivity(space, ev, base, base_rec) if params.sensitivity else []
    finally:
        ev.close()
        if client is not None:
            client.close()
    wall = time.perf_counter() - t0
    return present(space, base, base_rec, history, sens, ev, wall, params)


def _row(rec: dict, space: DesignSpace) -> dict:
    """One table row: the design (a categorical as ``<name>_index`` into its choices), the
    objectives, the constraints and ``feasible`` (1/0)."""
    row = {}
    for var in space.variables:
        value = rec["design"][var.name]
        if var.categorical:
            row[f"{var.name}_index"] = float(var.choices.index(value)) if value in var.choices else -1.0
        else:
            row[var.name] = float(value)
    row.update({o: rec["objectives"][o] for o in OBJECTIVES})    # a fixed column order, however the
    row.update({c: rec["constraints"][c] for c in CONSTRAINTS})   # record was stored (cache: sorted keys)
    row["feasible"] = float(rec["feasible"])
    return row


def pareto_records(history: list[dict]) -> list[dict]:
    """The feasible, non-dominated evaluations (unique designs, in the order first evaluated)."""
    seen, uniq = set(), []
    for r in history:
        if r["key"] not in seen:
            seen.add(r["key"])
            uniq.append(r)
    feas = [r for r in uniq if r["feasible"]]
    if not feas:
        return []
    mask = non_dominated(np.array([[r["objectives"][o] for o in OBJECTIVES] for r in feas]))
    return [r for r, m in zip(feas, mask) if m]


def _columns(rows: list[dict]) -> dict[str, np.ndarray]:
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]} if rows else {}


def sensitivity_table(space: DesignSpace, sens: list[dict]) -> dict[str, np.ndarray]:
    """Rows: the figures in :data:`SENSITIVITY_FIGURES` order (``figure_index``); columns: the variables."""
    cols = {"figure_index": np.arange(len(SENSITIVITY_FIGURES), dtype=float)}
    for row in sens:
        name = row["variable"] + ("_switch" if space.variables[space.names.index(row["variable"])].categorical else "")
        cols[name] = np.array([row[o] for o in SENSITIVITY_FIGURES], dtype=float)
    return cols


def present(space, base, base_rec, history, sens, ev, wall, params) -> ExperimentResult:
    par = pareto_records(history)
    uniq = {r["key"]: r for r in history}
    evals = [_row(r, space) for r in uniq.values()]
    pareto_rows = [_row(r, space) for r in par]
    thesis_row = _row(base_rec, space)
    tables = [Table("evaluations", _columns(evals)), Table("thesis_design", _columns([thesis_row]))]
    if pareto_rows:
        tables.append(Table("pareto", _columns(pareto_rows), parquet=True))
    if sens:
        tables.append(Table("sensitivity", sensitivity_table(space, sens)))
    figures = []
    if pareto_rows:
        panels = tuple(
            Panel(f"{OBJECTIVES[i]} vs {OBJECTIVES[j]}", OBJECTIVES[i], OBJECTIVES[j], (
                Line("evaluations", OBJECTIVES[i], OBJECTIVES[j], "all evaluated", "."),
                Line("pareto", OBJECTIVES[i], OBJECTIVES[j], "Pareto set (feasible, non-dominated)", "o"),
                Line("thesis_design", OBJECTIVES[i], OBJECTIVES[j], "thesis design", "r*")))
            for i, j in ((0, 1), (0, 2), (1, 2)))
        figures.append(Figure("pareto", "Cell design: Pareto set of the NSGA-II study, thesis design marked",
                              panels, ncols=3))
    best = {}
    for o in OBJECTIVES:
        if par:
            r = min(par, key=lambda rec: rec["objectives"][o])
            best[o] = {"design": r["design"], "objectives": r["objectives"], "constraints": r["constraints"]}
    summary = {
        "n_evaluations": ev.n_computed + ev.n_reused,
        "n_computed": ev.n_computed, "n_reused_from_cache": ev.n_reused,
        "n_unique_designs": len(uniq),
        "pareto": [{"design": r["design"], "objectives": r["objectives"], "constraints": r["constraints"]}
                   for r in par],
        "thesis_design": {"design": base, "objectives": base_rec["objectives"],
                          "constraints": base_rec["constraints"], "feasible": base_rec["feasible"],
                          "extra": base_rec["extra"]},
        "best_supply_kpa_for_100pct": min((r["objectives"]["supply_kpa_for_100pct"] for r in par), default=None),
        "best_per_objective": best,
        "pareto_extremes": {o: {"min": min(r["objectives"][o] for r in par), "max": max(r["objectives"][o] for r in par)}
                            for o in OBJECTIVES} if par else {},
        "sensitivity": sens,
        "optimiser": {"algorithm": "NSGA-II (pymoo)", "pop_size": int(params.pop_size),
                      "n_gen": int(params.n_gen), "seed": int(params.seed)},
        "study_wall_time_s": wall,
    }
    notes = [
        "Objectives are minimised; constraints g <= 0 are feasible. The thesis design is the data files' own values.",
        "The tracking objective uses each candidate's own ZN PID from a batched ultimate-gain search "
        f"({space.n_gains} gains, {space.refine} refinement): its grid steps Ku by "
        f"{100 * ((cell.load_params().control.kp_hi_v_m / cell.load_params().control.kp_lo_v_m) ** (1 / (space.n_gains - 1)) - 1):.0f} % "
        "before refinement, "
        "so small steps of a variable can move it in jumps (see the sensitivity table).",
        "sensitivity.csv: rows figure_index 0-4 = " + ", ".join(SENSITIVITY_FIGURES) + "; entries d ln f / d ln x "
        "(central differences), for the skin the relative change on switching; evaluations.csv skin_index "
        "indexes design.toml [variables.skin] choices.",
        "Centre deflection is the 152 mm skin sample's (Skin #1 or #2, mujoco.toml stringers), not the full cell skin.",
    ]
    children = {}
    for o, b in best.items():
        children[f"best_{o}"] = b["design"]
    runs: dict[str, ExperimentResult] = {}       # one cell-static run per distinct design
    for design in children.values():
        runs.setdefault(_canonical(design), None)
    runs = {k: _cell_static(space, json.loads(k)) for k in runs}
    static = {name: runs[_canonical(design)] for name, design in children.items()}
    summary["best_designs_cell_static"] = {
        name: {"folder": name, "complete": r.summary.get("complete", True),
               **{k: r.summary.get(k) for k in ("strain_at_585kpa", "strain_at_620kpa")}}
        for name, r in static.items()}
    return ExperimentResult("cell-design", tables, figures, summary, notes=notes, children=static)


def _cell_static(space: DesignSpace, design: dict) -> ExperimentResult:
    """cell-static (quick sizes) of one design: its own result, with its model parameters."""
    exp = experiments.get("cell-static")
    # the study reads the unloaded strains only: no loaded curves, the cell of design.toml
    # [evaluation] skin
    params = exp.resolve(True, {"skin": space.skin, "load_kpa": [0.0], **design_overrides(space, design)},
                         option="cell-design best")
    try:   # the design's skin-sample keys (mujoco.toml stringers) act on the study's own check only
        return exp.call(params, True, refuse_unused=False)
    except SimulationDiverged as exc:   # kept as a failed result of its own; the study stands
        return outcome.failure_result("cell-static", exc, "diverged", params)
