// pammorph.pam: one pneumatic line (supply -> 5/3 valve port -> tube -> chamber) feeding
// 1..N identical McKibben PAMs in parallel, as a MuJoCo actuator plugin.
//
// Physics (thesis numbering): orifice flow Eq. 5-7 (pneumatics.c), valve areas per port and
// direction from a CSV table over the signal voltage (§2.3.5), deadband leak, optional
// first-order spool lag, tube transport delay Eq. 13 and losses Eq. 14 (fv7) or Eq. 15-17
// (fv13) or the isothermal compressible tube with choking (isothermal), chamber pressure Eq. 4 or the adiabatic energy balance, the PAM volume V(P, eps),
// dV/deps and pull F(P, eps) from 2-D tables (§2.3.1, §2.3.3).
//
// One plugin instance is one line; every actuator that references it is one PAM on that
// line. All of the line's state is MuJoCo state (see native/README.md for the layout):
//   act (first actuator of the instance, actdim = K):
//     0: P - p0            chamber pressure (Pa), offset by the config pressure p0
//     1: m - m0            gas mass (kg), m0 = p0 (sum V(p0, eps_j at qpos0) + V_tube) / (R T)
//     [spool lag]          u - neutral, effective spool signal (V)
//     [tube delay > 0]     q_in, q_ex: valve flows of this step, handed to the delay line
//     [fv13]               g_in - 1, g_ex - 1: warm start of the fv13 iteration (m / m_0)
//   plugin_state: [0] number of steps that ended outside the PAM table, [1] ring index,
//     [2 .. 2+K) and [2+K .. 2+2K) the delay lines of the supply-side and exhaust-side flows:
//     the tube delay tau / dt = k + frac steps needs K = k + (frac > 0) slots, each holding the
//     air due at a coming step (their sum times h is the air in the tube).
// Discrete quantities (spool, valve flows for the delay line, fv13 warm start) are act
// variables whose act_dot = (new - old) / h, so one Euler step sets them to the value the
// reference computes; the delay line itself is shifted once per step in `advance`.
//
// Per physics step (the order of pammorph_mj.sim.coupling.SptaSimulation and PneumaticLine.step):
//   actuator_act_dot (state at t_n): spool u_{n+1} = u_n + (cmd - u_n)(1 - exp(-h/tau));
//     valve flows q(P_n, u_{n+1}); chamber flows c = q (k = 0) or the delay line's q_{n-k};
//     dP/dt by Eq. 4 with V = sum V_j + V_tube and dV/dt = sum dV/deps_j deps_j/dt; dm/dt.
//   compute: actuator_force_j = force_scale F(P_n, eps_j) (pull only; gear must be -1).
//   MuJoCo integrates act; advance pushes the step's valve flows into the delay line.
// Supply pressure (absolute, Pa): dynprm[0] of the instance's first actuator, so that
// mujoco.batch.Batch.expand('actuator_dynprm') gives each simulation its own.
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "common.h"
#include "pneumatics.h"
#include "plugins.h"

#define PLUGIN_NAME "pammorph.pam"

// The contract: every <config> attribute, and the line's MuJoCo state (native/README.md is
// rendered from these two tables). Adding an attribute is one row here plus the line that reads it.
static const pmAttr kAttrs[] = {
  // air (SPEC §1)
  PM_NUMBER("gas_constant", "287.05", "1", "1e4", "[]", "J/(kg K)", "gas constant R"),
  PM_NUMBER("temperature", "293.15", "150", "500", "[]", "K", "supply temperature T"),
  PM_NUMBER("gamma", "1.4", "1", "2", "(]", "", "ratio of specific heats"),
  PM_NUMBER("p_atm", "101325", "1e3", "2e5", "[]", "Pa", "exhaust (atmospheric) pressure"),
  PM_NUMBER("viscosity", "1.81e-5", "1e-6", "1e-3", "[]", "Pa s", "dynamic viscosity mu (Eq. 14, 16)"),
  // orifice law (Eq. 5-7)
  PM_CHOICE("orifice_law", "continuous", "continuous|thesis|iso6358", "orifice flow law (pneumatics/orifice.py)"),
  PM_NUMBER("p_cr", "0.3", "0", "1", "[)", "", "critical pressure ratio of the literal thesis law"),
  PM_NUMBER("p_cr_leak", "0.1", "0", "1", "[)", "", "critical pressure ratio of the deadband leak"),
  PM_NUMBER("iso_b", "0.3", "0", "1", "[)", "", "ISO 6358 critical ratio b"),
  PM_NUMBER("iso_m", "0.5", "0.1", "2", "[]", "", "ISO 6358 subsonic exponent m"),
  PM_NUMBER("iso_rho0", "1.185", "0.1", "10", "[]", "kg/m^3", "ISO 6358 reference density"),
  // chamber (Eq. 4)
  PM_CHOICE("chamber_model", "eq4", "eq4|energy", "Eq. 4, or the adiabatic energy balance"),
  PM_NUMBER("alpha_in", "1.4", "1", "1.4", "[]", "", "Eq. 4 inflow coefficient"),
  PM_NUMBER("alpha_out", "1.0", "1", "1.4", "[]", "", "Eq. 4 outflow coefficient"),
  PM_NUMBER("alpha_volume", "1.2", "1", "1.4", "[]", "", "Eq. 4 volume-change coefficient"),
  PM_NUMBER("p0", "p_atm", "1e3", "2e6", "[]", "Pa", "absolute pressure of the reset state (act = 0)"),
  // valve (§2.3.5)
  PM_TABLE("valve_areas", NULL, "valve areas over the signal, CSV voltage_v,in2_m2,ex2_m2,in4_m2,ex4_m2 covering [0, 10] V"),
  PM_CHOICE("port", "2", "2|4", "valve working port"),
  PM_NUMBER("deadband_low", "4.3", "0", "10", "(]", "V", "lower end of the leak region"),
  PM_NUMBER("deadband_high", "5.3", "deadband_low", "10", "()", "V", "upper end of the leak region"),
  PM_NUMBER("neutral", "4.8", "0", "10", "[]", "V", "spool position at reset"),
  PM_NUMBER("spool_tau", "0", "0", "1", "[]", "s", "first-order spool lag (0: none; datasheet 0.005)"),
  // tube (Eq. 13-17)
  PM_NUMBER("tube_length", NULL, "0", "20", "[]", "m", "tube length, valve to chamber"),
  PM_NUMBER("tube_bore", "0.00635", "1e-4", "0.05", "[]", "m", "tube bore"),
  PM_CHOICE("tube_loss", "fv13", "none|fv7|fv13|isothermal",
            "tube loss model: Eq. 14, Eq. 15-17, or the isothermal compressible tube with choking"),
  PM_CHOICE("inflow_regime", "turbulent", "laminar|turbulent", "fv13 friction law into the chamber"),
  PM_CHOICE("exhaust_regime", "laminar", "laminar|turbulent", "fv13 friction law out of the chamber"),
  // PAM tables and geometry (§2.3.1, §2.3.3)
  PM_TABLE("pam_force", NULL, "pull F(P, eps), N: grid CSV (p_abs_pa or p_gauge_psi, then the eps columns)"),
  PM_TABLE("pam_volume", NULL, "volume V(P, eps), m^3, on the same grid"),
  PM_TABLE("pam_dvolume", "", "dV/deps, m^3, on the same grid (absent: finite differences of V)"),
  PM_NUMBER("rest_length", NULL, "0", "10", "(]", "m", "tendon length at eps = 0"),
  PM_NUMBER("active_length", NULL, "0", "2", "(]", "m", "PAM active length L0: eps = (rest_length - tendon length) / L0"),
  PM_NUMBER("force_scale", "1", "0", "1", "(]", "", "multiplies the pull (mechanism efficiency)"),
};

// act of the instance's first actuator (in this order), then plugin_state
static const pmStateRow kState[] = {
  {"act", "1", "", "P - p0, Pa", "P = p0"},
  {"act", "1", "", "m - m0, kg; m0 = p0 (sum V(p0, eps_j at qpos0) + V_tube) / (R T)",
   "gas at p0 and the supply temperature in the qpos0 geometry"},
  {"act", "1", "spool_tau > 0", "u - neutral, V: the effective spool signal", "spool at neutral"},
  {"act", "2", "tau > 0", "q_in, q_ex, kg/s: this step's valve flows, handed to the delay line", "0"},
  {"act", "2", "tube_loss = fv13", "g_in - 1, g_ex - 1: fv13 warm starts (m / m0)", "1"},
  {"plugin_state", "1", "", "steps that ended with the pressure or a contraction outside the PAM table", "0"},
  {"plugin_state", "1", "tau > 0", "ring index of the delay line", "0"},
  {"plugin_state", "2 K", "tau > 0", "supply-side, then exhaust-side delay line: K = k + (frac > 0) slots each for "
   "tau / h = k + frac steps, each slot the air due at a coming step, kg/s", "0"},
};

static const pmContract kContract = {
  PLUGIN_NAME,
  "one pneumatic line (supply -> valve port -> tube -> chamber) feeding 1..N PAM actuators",
  kAttrs, (int)(sizeof(kAttrs) / sizeof(kAttrs[0])),
  kState, (int)(sizeof(kState) / sizeof(kState[0])),
};

typedef struct {
  int np, ne;
  double *p, *e;     // grids
  double *fvd;       // interleaved F, V, dV/deps (np x ne x 3), as PamTable._fvd
  int uniform;
  double p0, p1, e0, e1, inv_dp, inv_de;
} pmTable;

typedef struct {
  pmGas gas;
  pmTube tube;
  int energy;                    // chamber model: 0 Eq. 4, 1 energy balance
  double alpha_in, alpha_out, alpha_volume;
  double p0, m0;
  int nv;                        // valve table
  double *volt, *area_in, *area_ex;
  double deadband_low, deadband_high, neutral, spool_tau, spool_k;
  double tube_volume;
  int k, nring;                  // delay: whole steps k and fraction frac of tau / dt; ring slots
  double frac;                   // nring = k + (frac > 0)
  pmTable table;
  double rest_length, active_length, force_scale;
  int nact, *act;                // actuator ids of this instance (first one carries act)
  int na, iu, iq, ig;            // act layout: count and offsets (-1: absent)
  int nstate;
} pmLine;

//------------------------------------ tables ------------------------------------------------------

static void table_free(pmTable* t) {
  free(t->p);
  free(t->e);
  free(t->fvd);
  memset(t, 0, sizeof(*t));
}

static int increasing(const double* x, int n) {
  for (int i = 1; i < n; i++) if (!(x[i] > x[i - 1])) return 0;
  return 1;
}

// np.allclose(np.diff(x), x[1] - x[0], rtol=1e-9, atol=0) of PamTable
static int uniform_grid(const double* x, int n) {
  double d0 = x[1] - x[0];
  for (int i = 1; i < n; i++) {
    if (!(fabs((x[i] - x[i - 1]) - d0) <= 1e-9 * fabs(d0))) return 0;
  }
  return 1;
}

// one grid CSV of pam.py's write_grid_csv: header "p_abs_pa|p_gauge_psi, eps...", rows "p, values"
static int read_grid(pmConfig* c, const char* attr, const char* path, double** p, double** e,
                     double** val, int* np_, int* ne) {
  pmCsv t;
  if (!pm_table_csv(c, attr, path, &t)) {
    return 0;
  }
  int gauge = 0;
  if (!strcmp(t.header[0], "p_gauge_psi")) {
    gauge = 1;
  } else if (strcmp(t.header[0], "p_abs_pa")) {
    pm_fail(c, "attribute %s: %s: first header cell must be p_abs_pa or p_gauge_psi, got '%s'",
            attr, path, t.header[0]);
    pm_csv_free(&t);
    return 0;
  }
  if (t.ncol < 3 || t.nrow < 2) {
    pm_fail(c, "attribute %s: %s: need at least 2 eps columns and 2 pressure rows", attr, path);
    pm_csv_free(&t);
    return 0;
  }
  *ne = t.ncol - 1;
  *np_ = t.nrow;
  *e = (double*)malloc(sizeof(double) * *ne);
  *p = (double*)malloc(sizeof(double) * *np_);
  *val = (double*)malloc(sizeof(double) * *ne * *np_);
  for (int j = 0; j < *ne; j++) {
    char* end = NULL;
    (*e)[j] = strtod(t.header[j + 1], &end);
    if (end == t.header[j + 1] || *end || !isfinite((*e)[j])) {
      pm_fail(c, "attribute %s: %s: header cell '%s' is not a number", attr, path, t.header[j + 1]);
    }
  }
  for (int i = 0; i < *np_; i++) {
    double x = t.data[i * t.ncol];
    // units.psig_to_pa: psig * PSI_PA + P_ATM_PA
    (*p)[i] = gauge ? x * 6894.757293168361 + 101325.0 : x;
    for (int j = 0; j < *ne; j++) (*val)[i * *ne + j] = t.data[i * t.ncol + j + 1];
  }
  pm_csv_free(&t);
  if (!increasing(*p, *np_) || !increasing(*e, *ne)) {
    pm_fail(c, "attribute %s: %s: pressures and eps must be strictly increasing", attr, path);
  }
  return !c->err[0];
}

// np.gradient(v, e, axis=1, edge_order=2), as PamTable does for a table without dV/deps
static void gradient_eps(const double* v, const double* e, int np_, int ne, double* out) {
  int uni = 1;
  double dx0 = e[1] - e[0];
  for (int j = 1; j < ne - 1; j++) if ((e[j + 1] - e[j]) != dx0) uni = 0;
  for (int i = 0; i < np_; i++) {
    const double* f = v + i * ne;
    double* o = out + i * ne;
    if (uni) {
      for (int j = 1; j < ne - 1; j++) o[j] = (f[j + 1] - f[j - 1]) / (2. * dx0);
      double a = -1.5 / dx0, b = 2. / dx0, c = -0.5 / dx0;
      o[0] = a * f[0] + b * f[1] + c * f[2];
      a = 0.5 / dx0; b = -2. / dx0; c = 1.5 / dx0;
      o[ne - 1] = a * f[ne - 3] + b * f[ne - 2] + c * f[ne - 1];
    } else {
      for (int j = 1; j < ne - 1; j++) {
        double dx1 = e[j] - e[j - 1], dx2 = e[j + 1] - e[j];
        double a = -(dx2) / (dx1 * (dx1 + dx2));
        double b = (dx2 - dx1) / (dx1 * dx2);
        double c = dx1 / (dx2 * (dx1 + dx2));
        o[j] = a * f[j - 1] + b * f[j] + c * f[j + 1];
      }
      double dx1 = e[1] - e[0], dx2 = e[2] - e[1];
      double a = -(2. * dx1 + dx2) / (dx1 * (dx1 + dx2));
      double b = (dx1 + dx2) / (dx1 * dx2);
      double c = -dx1 / (dx2 * (dx1 + dx2));
      o[0] = a * f[0] + b * f[1] + c * f[2];
      dx1 = e[ne - 2] - e[ne - 3];
      dx2 = e[ne - 1] - e[ne - 2];
      a = (dx2) / (dx1 * (dx1 + dx2));
      b = -(dx2 + dx1) / (dx1 * dx2);
      c = (2. * dx2 + dx1) / (dx2 * (dx1 + dx2));
      o[ne - 1] = a * f[ne - 3] + b * f[ne - 2] + c * f[ne - 1];
    }
  }
}

static int load_table(pmConfig* c, pmTable* t, const char* force, const char* volume,
                      const char* dvolume) {
  double *pf = NULL, *ef = NULL, *f = NULL, *pv = NULL, *ev = NULL, *v = NULL;
  double *pd = NULL, *ed = NULL, *dv = NULL;
  int np_ = 0, ne = 0, npv = 0, nev = 0, npd = 0, ned = 0;
  int ok = read_grid(c, "pam_force", force, &pf, &ef, &f, &np_, &ne) &&
           read_grid(c, "pam_volume", volume, &pv, &ev, &v, &npv, &nev);
  if (ok && (npv != np_ || nev != ne || memcmp(pf, pv, sizeof(double) * np_) ||
             memcmp(ef, ev, sizeof(double) * ne))) {
    pm_fail(c, "attributes pam_force and pam_volume: the two tables must share one pressure x eps grid");
    ok = 0;
  }
  if (ok && dvolume) {
    ok = read_grid(c, "pam_dvolume", dvolume, &pd, &ed, &dv, &npd, &ned);
    if (ok && (npd != np_ || ned != ne || memcmp(pf, pd, sizeof(double) * np_) ||
               memcmp(ef, ed, sizeof(double) * ne))) {
      pm_fail(c, "attributes pam_force and pam_dvolume: the two tables must share one pressure x eps grid");
      ok = 0;
    }
  }
  if (ok) {
    for (int i = 0; i < np_ * ne; i++) {
      if (f[i] < 0.0) {
        pm_fail(c, "attribute pam_force: %s: force must be >= 0 (a PAM only pulls), found %g", force, f[i]);
        ok = 0;
        break;
      }
      if (!(v[i] > 0.0)) {
        pm_fail(c, "attribute pam_volume: %s: volume must be > 0, found %g", volume, v[i]);
        ok = 0;
        break;
      }
    }
  }
  if (ok) {
    if (!dv) {
      dv = (double*)malloc(sizeof(double) * np_ * ne);
      gradient_eps(v, ef, np_, ne, dv);
    }
    t->np = np_;
    t->ne = ne;
    t->p = pf;
    t->e = ef;
    pf = ef = NULL;
    t->fvd = (double*)malloc(sizeof(double) * 3 * np_ * ne);
    for (int i = 0; i < np_ * ne; i++) {
      t->fvd[3 * i] = f[i];
      t->fvd[3 * i + 1] = v[i];
      t->fvd[3 * i + 2] = dv[i];
    }
    t->uniform = uniform_grid(t->p, np_) && uniform_grid(t->e, ne);
    t->p0 = t->p[0];
    t->p1 = t->p[np_ - 1];
    t->e0 = t->e[0];
    t->e1 = t->e[ne - 1];
    t->inv_dp = (double)(np_ - 1) / (t->p1 - t->p0);
    t->inv_de = (double)(ne - 1) / (t->e1 - t->e0);
  }
  free(pf); free(ef); free(f); free(pv); free(ev); free(v); free(pd); free(ed); free(dv);
  return ok;
}

static int bisect_right(const double* x, int n, double v) {
  int lo = 0, hi = n;
  while (lo < hi) {
    int mid = (lo + hi) / 2;
    if (v < x[mid]) hi = mid; else lo = mid + 1;
  }
  return lo;
}

// PamTable.lookup: bilinear (F, V, dV/deps) at (p, eps); outside the grid the point is
// clamped to it and 1 is returned (the reference refuses such a state)
static int table_lookup(const pmTable* t, double p, double eps, double out[3]) {
  int outside = 0;
  if (!(p >= t->p0)) { p = t->p0; outside = 1; }
  if (!(p <= t->p1)) { p = t->p1; outside = 1; }
  if (!(eps >= t->e0)) { eps = t->e0; outside = 1; }
  if (!(eps <= t->e1)) { eps = t->e1; outside = 1; }
  int ne = t->ne, i, j;
  double wp, we;
  if (t->uniform) {
    double fp = (p - t->p0) * t->inv_dp;
    double fe = (eps - t->e0) * t->inv_de;
    i = (int)fp;
    j = (int)fe;
    if (i > t->np - 2) i = t->np - 2;
    if (j > ne - 2) j = ne - 2;
    wp = fp - i;
    we = fe - j;
  } else {
    i = bisect_right(t->p, t->np, p) - 1;
    j = bisect_right(t->e, ne, eps) - 1;
    i = i < 0 ? 0 : (i > t->np - 2 ? t->np - 2 : i);
    j = j < 0 ? 0 : (j > ne - 2 ? ne - 2 : j);
    wp = (p - t->p[i]) / (t->p[i + 1] - t->p[i]);
    we = (eps - t->e[j]) / (t->e[j + 1] - t->e[j]);
  }
  const double* q = t->fvd;
  int k00 = 3 * (i * ne + j);
  int k10 = k00 + 3 * ne;
  double a00 = (1.0 - wp) * (1.0 - we);
  double a01 = (1.0 - wp) * we;
  double a10 = wp * (1.0 - we);
  double a11 = wp * we;
  for (int c = 0; c < 3; c++) {
    out[c] = a00 * q[k00 + c] + a01 * q[k00 + 3 + c] + a10 * q[k10 + c] + a11 * q[k10 + 3 + c];
  }
  return outside;
}

//------------------------------------ configuration -----------------------------------------------

static void line_free(pmLine* L) {
  if (!L) return;
  free(L->volt);
  free(L->area_in);
  free(L->area_ex);
  free(L->act);
  table_free(&L->table);
  free(L);
}

// tube delay (Eq. 13, tau = L/c) in steps d = tau / dt = k + frac, as tubing.split_delay: a
// delay within 1e-9 of a whole number of steps is whole; returns the ring slots k + (frac > 0)
static int split_delay(const pmGas* g, double length, double dt, int* k, double* frac) {
  double d = length / g->speed_of_sound / dt;
  if (fabs(d - rint(d)) <= 1e-9) {
    *k = (int)rint(d);
    *frac = 0.0;
  } else {
    *k = (int)floor(d);
    *frac = d - *k;
  }
  return *k + (*frac > 0.0);
}

// everything nstate needs, without reading files
static void parse_gas_tube(pmConfig* c, pmGas* g, pmTube* t) {
  g->gas_constant = pm_number(c, "gas_constant");
  g->temperature = pm_number(c, "temperature");
  g->gamma = pm_number(c, "gamma");
  g->p_atm = pm_number(c, "p_atm");
  g->viscosity = pm_number(c, "viscosity");
  g->law = pm_pick(c, "orifice_law");
  g->p_cr = pm_number(c, "p_cr");
  g->p_cr_leak = pm_number(c, "p_cr_leak");
  g->iso_b = pm_number(c, "iso_b");
  g->iso_m = pm_number(c, "iso_m");
  g->iso_rho0 = pm_number(c, "iso_rho0");
  pm_gas_derive(g);
  t->length = pm_number(c, "tube_length");
  t->bore = pm_number(c, "tube_bore");
  t->loss = pm_pick(c, "tube_loss");
  t->turb_into = pm_pick(c, "inflow_regime");
  t->turb_out = pm_pick(c, "exhaust_regime");
}

static int state_size(int k) { return k >= 1 ? 2 + 2 * k : 1; }

static int act_size(const pmTube* t, int k, double spool_tau, int* iu, int* iq, int* ig) {
  int n = 2;
  *iu = spool_tau > 0 ? n++ : -1;
  *iq = -1;
  if (k >= 1) { *iq = n; n += 2; }
  *ig = -1;
  if (t->loss == PM_LOSS_FV13) { *ig = n; n += 2; }
  return n;
}

// the act layout for Python (pammorph_mj.models.pam_actuator.act_layout): returns K and writes
// the offsets of the spool, the delayed flows and the fv13 warm starts (-1: absent)
__attribute__((visibility("default"))) int pammorph_mj_pam_act_layout(double spool_tau, int k, int fv13,
                                                                      int* offsets) {
  pmTube t;
  t.loss = fv13 ? PM_LOSS_FV13 : PM_LOSS_NONE;
  return act_size(&t, k, spool_tau, offsets, offsets + 1, offsets + 2);
}

// the valve area table (ValveAreas.from_csv format): the port's inlet and exhaust columns
static void read_valve_areas(pmConfig* cp, pmLine* L, const char* areas, int port) {
  pmCsv t;
  static const char* const expected[] = {"voltage_v", "in2_m2", "ex2_m2", "in4_m2", "ex4_m2"};
  if (pm_table_csv(cp, "valve_areas", areas, &t)) {
    int hdr = t.ncol == 5;
    for (int j = 0; hdr && j < 5; j++) hdr = !strcmp(t.header[j], expected[j]);
    if (!hdr) {
      pm_fail(cp, "attribute valve_areas: %s: header must be voltage_v,in2_m2,ex2_m2,in4_m2,ex4_m2", areas);
    } else if (t.nrow < 2) {
      pm_fail(cp, "attribute valve_areas: %s: need at least 2 rows", areas);
    } else {
      L->nv = t.nrow;
      L->volt = (double*)malloc(sizeof(double) * t.nrow);
      L->area_in = (double*)malloc(sizeof(double) * t.nrow);
      L->area_ex = (double*)malloc(sizeof(double) * t.nrow);
      int ci = port == 4 ? 3 : 1, ce = port == 4 ? 4 : 2;
      for (int i = 0; i < t.nrow; i++) {
        L->volt[i] = t.data[5 * i];
        L->area_in[i] = t.data[5 * i + ci];
        L->area_ex[i] = t.data[5 * i + ce];
        for (int j = 1; j < 5; j++) {
          double a = t.data[5 * i + j];
          if (!(a >= 0.0 && a <= 1e-3)) {
            pm_fail(cp, "attribute valve_areas: %s: %s=%g in row %d is outside [0, 0.001] m^2",
                    areas, expected[j], a, i + 1);
          }
        }
      }
      if (!increasing(L->volt, L->nv)) {
        pm_fail(cp, "attribute valve_areas: %s: voltage_v must be strictly increasing", areas);
      } else if (L->volt[0] > 0.0 || L->volt[L->nv - 1] < 10.0) {
        pm_fail(cp, "attribute valve_areas: %s: voltage_v must cover [0, 10] V, got [%g, %g]",
                areas, L->volt[0], L->volt[L->nv - 1]);
      }
    }
    pm_csv_free(&t);
  }
}

// the line's actuators: their layout, transmission, gear, supply and reference configuration;
// the line's state sizes and initial air mass
static void check_actuators(pmConfig* cp, pmLine* L, const mjModel* m, int instance) {
  double dt = m->opt.timestep;
  if (!cp->err[0]) {
    L->act = (int*)malloc(sizeof(int) * (m->nu ? m->nu : 1));
    for (int a = 0; a < m->nu; a++) {
      if (m->actuator_plugin[a] == instance) L->act[L->nact++] = a;
    }
    if (!L->nact) pm_fail(cp, "no actuator references this instance");
  }
  if (!cp->err[0]) {
    L->nring = split_delay(&L->gas, L->tube.length, dt, &L->k, &L->frac);
    L->na = act_size(&L->tube, L->nring, L->spool_tau, &L->iu, &L->iq, &L->ig);
    L->nstate = state_size(L->nring);
    L->spool_k = L->spool_tau > 0 ? 1.0 - exp(-dt / L->spool_tau) : 1.0;
    // Tube.volume_m3: (pi D^2 / 4) L
    L->tube_volume = M_PI * pow(L->tube.bore, 2.0) / 4.0 * L->tube.length;
    double vsum = 0.0;
    for (int n = 0; n < L->nact && !cp->err[0]; n++) {
      int a = L->act[n];
      const char* an = mj_id2name(m, mjOBJ_ACTUATOR, a);
      an = an ? an : "(unnamed)";
      int want = n == 0 ? L->na : 0;
      if (m->actuator_actnum[a] != want) {
        pm_fail(cp, "actuator '%s' needs actdim=\"%d\" (got %d): the line's state (pressure, mass%s%s%s) "
                "sits on the instance's first actuator, the others have actdim=\"0\"",
                an, want, m->actuator_actnum[a], L->iu >= 0 ? ", spool" : "",
                L->iq >= 0 ? ", 2 delayed flows" : "", L->ig >= 0 ? ", 2 fv13 warm starts" : "");
        break;
      }
      if (m->actuator_dyntype[a] != mjDYN_NONE) {
        pm_fail(cp, "actuator '%s' must have dyntype none (the plugin integrates its own state)", an);
        break;
      }
      if (m->actuator_trntype[a] != mjTRN_TENDON) {
        pm_fail(cp, "actuator '%s' must act on a tendon (the PAM's length is a tendon length)", an);
        break;
      }
      const mjtNum* gear = m->actuator_gear + 6 * a;
      if (gear[0] != -1.0) {
        pm_fail(cp, "actuator '%s' needs gear=\"-1\" (a PAM pulls: positive force shortens the "
                "tendon), got %g", an, gear[0]);
        break;
      }
      double supply = m->actuator_dynprm[mjNDYN * L->act[0]];
      if (n == 0 && !(supply >= 1.0e5 && supply <= 1.2e6)) {
        pm_fail(cp, "actuator '%s': dynprm[0] is the supply pressure (absolute) = %g Pa, outside the "
                "allowed range [100000, 1200000] Pa", an, supply);
        break;
      }
      double l0 = m->tendon_length0[m->actuator_trnid[2 * a]];
      double eps0 = (L->rest_length - l0) / L->active_length;
      double fvd[3];
      if (table_lookup(&L->table, L->p0, eps0, fvd)) {
        pm_fail(cp, "actuator '%s': the model's reference configuration (qpos0: tendon length %g m, "
                "eps %g) or p0=%g Pa lies outside the PAM table (p [%g, %g] Pa, eps [%g, %g])",
                an, l0, eps0, L->p0, L->table.p0, L->table.p1, L->table.e0, L->table.e1);
        break;
      }
      vsum += fvd[1];
    }
    L->m0 = L->p0 * (vsum + L->tube_volume) / L->gas.rt;
  }
}

static pmLine* line_create(const mjModel* m, int instance, char* err) {
  pmConfig c;
  pm_config_init(&c, m, instance, &kContract);
  pmLine* L = (pmLine*)calloc(1, sizeof(pmLine));
  parse_gas_tube(&c, &L->gas, &L->tube);
  L->energy = pm_pick(&c, "chamber_model");
  L->alpha_in = pm_number(&c, "alpha_in");
  L->alpha_out = pm_number(&c, "alpha_out");
  L->alpha_volume = pm_number(&c, "alpha_volume");
  L->p0 = pm_number(&c, "p0");
  int port = pm_pick(&c, "port") ? 4 : 2;
  L->deadband_low = pm_number(&c, "deadband_low");
  L->deadband_high = pm_number(&c, "deadband_high");
  L->neutral = pm_number(&c, "neutral");
  L->spool_tau = pm_number(&c, "spool_tau");
  L->rest_length = pm_number(&c, "rest_length");
  L->active_length = pm_number(&c, "active_length");
  L->force_scale = pm_number(&c, "force_scale");
  const char* areas = pm_text(&c, "valve_areas");
  const char* force = pm_text(&c, "pam_force");
  const char* volume = pm_text(&c, "pam_volume");
  const char* dvolume = pm_text(&c, "pam_dvolume");

  if (!c.err[0]) read_valve_areas(&c, L, areas, port);
  if (!c.err[0]) {
    load_table(&c, &L->table, force, volume, dvolume);
  }

  check_actuators(&c, L, m, instance);
  if (c.err[0]) {
    snprintf(err, PM_ERRLEN, "%s", c.err);
    line_free(L);
    return NULL;
  }
  return L;
}

//------------------------------------ callbacks ---------------------------------------------------

static int pam_nstate(const mjModel* m, int instance) {
  pmConfig c;
  pm_config_init(&c, m, instance, &kContract);
  pmGas g;
  pmTube t;
  parse_gas_tube(&c, &g, &t);
  if (c.err[0]) return 1;  // init reports the error
  int k;
  double frac;
  return state_size(split_delay(&g, t.length, m->opt.timestep, &k, &frac));
}

static int pam_init(const mjModel* m, mjData* d, int instance) {
  char err[PM_ERRLEN];
  pmLine* L = line_create(m, instance, err);
  if (!L) {
    mju_warning("%s", err);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)L;
  return 0;
}

static void pam_destroy(mjData* d, int instance) {
  line_free((pmLine*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void pam_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  pmLine* L = (pmLine*)plugin_data;
  int n = L ? L->nstate : pam_nstate(m, instance);
  for (int i = 0; i < n; i++) plugin_state[i] = 0.0;
}

// the valve command: ctrl of the first actuator, clamped to ctrlrange if ctrllimited
static double valve_command(const mjModel* m, const mjData* d, int a) {
  double u = d->ctrl[a];
  if (m->actuator_ctrllimited[a] && !mjDISABLED(mjDSBL_CLAMPCTRL)) {
    u = mju_clip(u, m->actuator_ctrlrange[2 * a], m->actuator_ctrlrange[2 * a + 1]);
  }
  return u;
}

// what the delay line's schedule (line 0: supply side, 1: exhaust side) delivers at this step:
// (1 - frac) q_{n-k} + frac q_{n-k-1}; with k = 0 it includes this step's share of q_n
static double delay_out(const pmLine* L, const mjtNum* s, int line, double q) {
  double c = s[2 + line * L->nring + (int)s[1]];
  if (L->k == 0) c += L->frac > 0.0 ? (1.0 - L->frac) * q : q;
  return c;
}

static void pam_act_dot(const mjModel* m, mjData* d, int instance) {
  pmLine* L = (pmLine*)d->plugin_data[instance];
  const pmGas* g = &L->gas;
  int a0 = L->act[0];
  int adr = m->actuator_actadr[a0];
  const mjtNum* act = d->act + adr;
  mjtNum* act_dot = d->act_dot + adr;
  double h = m->opt.timestep;
  double p = L->p0 + act[0];
  double mass = L->m0 + act[1];
  double p_supply = m->actuator_dynprm[mjNDYN * a0];

  // 1. spool (datasheet 5 ms lag, optional): exact first-order step over h
  double cmd = valve_command(m, d, a0);
  double u;
  if (L->iu >= 0) {
    double u_old = L->neutral + act[L->iu];
    u = u_old + (cmd - u_old) * L->spool_k;
    act_dot[L->iu] = ((u - L->neutral) - act[L->iu]) / h;
  } else {
    u = cmd;
  }

  // 2. valve port: supply-side and exhaust-side paths (areas vs voltage, deadband leak)
  double a_in = pm_interp(u, L->volt, L->area_in, L->nv);
  double a_ex = pm_interp(u, L->volt, L->area_ex, L->nv);
  int leak = L->deadband_low <= u && u <= L->deadband_high;
  double g_in = 1.0, g_ex = 1.0;
  if (L->ig >= 0) {
    g_in = 1.0 + act[L->ig];
    g_ex = 1.0 + act[L->ig + 1];
  }
  double g_in0 = g_in, g_ex0 = g_ex;
  double q_in = pm_path_flow(g, &L->tube, a_in, p_supply, p, leak, &g_in);
  double q_ex = pm_path_flow(g, &L->tube, a_ex, g->p_atm, p, leak, &g_ex);
  if (L->ig >= 0) {
    act_dot[L->ig] = g_in != g_in0 ? ((g_in - 1.0) - act[L->ig]) / h : 0.0;
    act_dot[L->ig + 1] = g_ex != g_ex0 ? ((g_ex - 1.0) - act[L->ig + 1]) / h : 0.0;
  }

  // 3. tube transport delay (Eq. 13)
  double c_in = q_in, c_ex = q_ex;
  if (L->iq >= 0) {
    act_dot[L->iq] = (q_in - act[L->iq]) / h;
    act_dot[L->iq + 1] = (q_ex - act[L->iq + 1]) / h;
    c_in = delay_out(L, d->plugin_state + m->plugin_stateadr[instance], 0, q_in);
    c_ex = delay_out(L, d->plugin_state + m->plugin_stateadr[instance], 1, q_ex);
  }
  double inflow = (c_in > 0.0 ? c_in : 0.0) + (c_ex > 0.0 ? c_ex : 0.0);
  double outflow = (-c_in > 0.0 ? -c_in : 0.0) + (-c_ex > 0.0 ? -c_ex : 0.0);

  // 4. chamber volume of the PAMs on this line (tables, §2.3.3) and its rate
  double vol = 0.0, dvdt = 0.0;
  for (int n = 0; n < L->nact; n++) {
    int a = L->act[n];
    int ten = m->actuator_trnid[2 * a];
    double eps = (L->rest_length - d->ten_length[ten]) / L->active_length;
    double fvd[3];
    table_lookup(&L->table, p, eps, fvd);
    vol += fvd[1];
    dvdt += fvd[2] * (-d->ten_velocity[ten] / L->active_length);
  }
  double volume = vol + L->tube_volume;

  // 5. chamber pressure: Eq. 4, or the adiabatic energy balance with T_g = P V / (m R)
  double dp;
  if (L->energy) {
    double ga = g->gamma;
    double t_gas = p * volume / (mass * g->gas_constant);
    dp = ga * g->gas_constant / volume * (g->temperature * inflow - t_gas * outflow)
         - ga * p * dvdt / volume;
  } else {
    dp = g->rt / volume * (L->alpha_in * inflow - L->alpha_out * outflow)
         - L->alpha_volume * p * dvdt / volume;
  }
  act_dot[0] = dp;
  act_dot[1] = inflow - outflow;
}

static void pam_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  pmLine* L = (pmLine*)d->plugin_data[instance];
  double p = L->p0 + d->act[m->actuator_actadr[L->act[0]]];
  for (int n = 0; n < L->nact; n++) {
    int a = L->act[n];
    int ten = m->actuator_trnid[2 * a];
    double eps = (L->rest_length - d->ten_length[ten]) / L->active_length;
    double fvd[3];
    table_lookup(&L->table, p, eps, fvd);
    d->actuator_force[a] = L->force_scale * fvd[0];   // pull F(P, eps) >= 0 (§2.3.1)
  }
}

static void pam_advance(const mjModel* m, mjData* d, int instance) {
  pmLine* L = (pmLine*)d->plugin_data[instance];
  mjtNum* s = d->plugin_state + m->plugin_stateadr[instance];
  const mjtNum* act = d->act + m->actuator_actadr[L->act[0]];
  if (L->iq >= 0) {
    // the delay line (tubing.DelayLine): slot (idx + j) % nring is due j steps from now; this
    // step's slot was delivered, then q_n is scheduled as (1 - frac) q_n at n + k and the rest
    // at n + k + 1, so each flow is delivered once in full
    int idx = (int)s[1], K = L->nring;
    for (int line = 0; line < 2; line++) {
      mjtNum* ring = s + 2 + line * K;
      double q = act[L->iq + line];
      double a = L->frac > 0.0 ? (1.0 - L->frac) * q : q;
      ring[idx] = 0.0;
      if (L->k >= 1) ring[(idx + L->k) % K] += a;
      if (L->frac > 0.0) ring[(idx + L->k + 1) % K] += q - a;
    }
    s[1] = (idx + 1) % K;
  }
  // flag a step that ended outside the PAM table (pressure, or any PAM's contraction)
  double p = L->p0 + act[0];
  int outside = !(p >= L->table.p0 && p <= L->table.p1);
  for (int n = 0; n < L->nact && !outside; n++) {
    int ten = m->actuator_trnid[2 * L->act[n]];
    double eps = (L->rest_length - d->ten_length[ten]) / L->active_length;
    outside = !(eps >= L->table.e0 && eps <= L->table.e1);
  }
  if (outside) s[0] += 1.0;
}

void pm_register_pam(void) {
  const char* const* names = pm_contract_add(&kContract);
  if (mjp_getPlugin(PLUGIN_NAME, NULL)) {
    return;  // already registered (the library loaded twice under two paths)
  }
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = PLUGIN_NAME;
  plugin.capabilityflags |= mjPLUGIN_ACTUATOR;
  plugin.nattribute = kContract.nattr;
  plugin.attributes = names;
  plugin.nstate = pam_nstate;
  plugin.init = pam_init;
  plugin.destroy = pam_destroy;
  plugin.reset = pam_reset;
  plugin.compute = pam_compute;
  plugin.advance = pam_advance;
  plugin.actuator_act_dot = pam_act_dot;
  mjp_registerPlugin(&plugin);
}
