// pammorph.skinrom: the cell skin's converged out-of-plane model, reduced to r Ritz coordinates,
// as a MuJoCo passive-force plugin (thesis §3.4.2-3; the numpy reference is
// pammorph_mj/models/skin_rom.py: solve, and the tables it builds from skin_fe).
//
// The skin's potential in the Ritz coordinates a, at the cell pitch p = L / n_cells (L the
// length of the cell's skin tendon, the cells identical and in series):
//
//   Pi(a; p) = 1/2 a^T A(p) a + N(p) Q + c Q^2 / 2 - P . B(p)^T a,   Q = 1/2 a^T G(p) a
//
// A, G (r x r, symmetric), B (r x n_modes) and N are tabulated on pitch nodes with their pitch
// derivatives (the `table` attribute) and interpolated by cubic Hermite polynomials. Every
// mj_passive: Newton on dPi/da = 0 from the a in plugin_state (r x r Cholesky, to newton_tol),
// then the end pull F = dPi/dL = (1 / n_cells) dPi/dp at fixed a (envelope theorem) is applied
// along the skin tendon: qfrc_passive -= F J_tendon. The solved a (and the diagnostics) go to
// plugin_state in advance, so the next step starts from it; mj_getState/mj_setState, rollout and
// Batch carry it with the pressure inputs.
//
// Input: the chordwise pressure modes' amplitudes P (Pa) are the first n_modes entries of
// plugin_state, written by the caller between steps (never integrated).
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "common.h"
#include "plugins.h"

#define PLUGIN_NAME "pammorph.skinrom"
#define ROM_NDIAG 4
#define ROM_MAXRANK 64

static const pmAttr kAttrs[] = {
  PM_TABLE("table", NULL, "the reduced matrices: CSV pitch,slope,c0..; per pitch node a value row (slope 0) and its derivative row (slope 1)"),
  PM_NUMBER("rank", NULL, "1", "64", "[]", "", "r, the Ritz coordinates"),
  PM_NUMBER("n_modes", "1", "1", "8", "[]", "", "chordwise pressure modes (inputs)"),
  PM_NUMBER("n_cells", NULL, "1", "1000", "[]", "", "cells in series along the tendon (p = L / n_cells)"),
  PM_TEXT("tendon", NULL, "the cell's skin tendon: its length is the span, the end pull acts along it"),
  PM_NUMBER("stretch_c", "0", "0", "1e9", "[]", "N/m per J/(N/m)", "membrane stretch constant c (tension N + c Q)"),
  PM_NUMBER("pressure", "0", "-1e7", "1e7", "[]", "Pa", "uniform pressure (mode 0) at reset"),
  PM_NUMBER("newton_tol", "1e-12", "0", "1e-3", "(]", "", "Newton stops at max|da| <= newton_tol max|a|"),
  PM_NUMBER("max_iter", "30", "1", "1000", "[]", "", "Newton iterations before the solve is reported as failed"),
  // drawing (visualize): the deformed FMC on a grid of FE nodes and the ribs
  PM_TABLE("visual", "", "the drawn FMC nodes: CSV x,y_ref,y_slope,phi0.. (row-major grid, visual_nx a row; y = y_ref + y_slope (p - visual_pitch_ref), w = phi . a)"),
  PM_NUMBER("visual_nx", "0", "0", "1000", "[]", "", "nodes a row of the visual grid (required with visual)"),
  PM_NUMBER("visual_pitch_ref", "1", "0", "1", "(]", "m", "the pitch of y_ref"),
  PM_TEXT("visual_site", "", "the site at the root rib's centre line the grid is drawn from (required with visual)"),
  PM_NUMBER("visual_z", "0", "-1", "1", "[]", "m", "height of the FMC above visual_site"),
  PM_NUMBER("visual_scale", "1", "0", "1e4", "(]", "", "deflection exaggeration of the drawing"),
  PM_TEXT("visual_ribs", "", "'row hx hy hz ...': the grid rows on rib centre lines and the rib box's half sizes (m)"),
};

static const pmStateRow kState[] = {
  {"plugin_state", "n_modes", "", "chordwise pressure mode amplitudes P_m, Pa (an input, never integrated)", "pressure, 0, .."},
  {"plugin_state", "rank", "", "the Ritz coordinates a of the last solve (the next solve's start)", "0"},
  {"plugin_state", "4", "", "the last solve's Newton iterations, last update max|da|, failed flag (1: not converged), "
   "end pull dPi/dL (N, +: pulls the cap in)", "0"},
};

static const pmContract kContract = {
  PLUGIN_NAME, "the cell skin's reduced converged out-of-plane model: quasi-static Ritz solve and end pull (passive)",
  kAttrs, (int)(sizeof(kAttrs) / sizeof(kAttrs[0])),
  kState, (int)(sizeof(kState) / sizeof(kState[0])),
};

typedef struct {
  int r, nm, ncell, nnode, ncol, tendon, max_iter;
  double c, p_default, tol;
  double* xp;      // nnode pitch nodes
  double* val;     // nnode x ncol
  double* slo;     // nnode x ncol
  double* v;       // ncol: interpolated value
  double* dv;      // ncol: interpolated derivative
  double *A, *G, *H, *ga, *g, *a;  // r x r, r x r, r x r, r, r, r
  double diag[ROM_NDIAG];
  // drawing
  int vn, vnx, vsite, nrib;
  double vpref, vz, vscale, rib_half[3];
  double* vis;     // vn x (3 + r)
  int* rib_rows;
  double* vpos;    // vn x 3
} pmRom;

static void rom_free(pmRom* R) {
  if (!R) return;
  free(R->xp);
  free(R->val);
  free(R->slo);
  free(R->v);
  free(R->dv);
  free(R->A);
  free(R->G);
  free(R->H);
  free(R->ga);
  free(R->g);
  free(R->a);
  free(R->vis);
  free(R->rib_rows);
  free(R->vpos);
  free(R);
}

static void read_visual(pmConfig* c, const mjModel* m, pmRom* R) {
  const char* name = pm_text(c, "visual");
  if (!name || c->err[0]) return;
  R->vnx = (int)pm_number(c, "visual_nx");
  R->vpref = pm_number(c, "visual_pitch_ref");
  R->vz = pm_number(c, "visual_z");
  R->vscale = pm_number(c, "visual_scale");
  const char* site = pm_text(c, "visual_site");
  R->vsite = site ? mj_name2id(m, mjOBJ_SITE, site) : -1;
  if (!c->err[0] && R->vsite < 0) pm_fail(c, "visual_site: no site named '%s'", site ? site : "");
  pmCsv t;
  if (c->err[0] || !pm_table_csv(c, "visual", name, &t)) return;
  if (t.ncol != 3 + R->r || R->vnx < 2 || t.nrow % R->vnx || t.nrow < 2 * R->vnx) {
    pm_fail(c, "visual: %d x %d, needs %d columns and rows of visual_nx=%d nodes (>= 2 rows)", t.nrow, t.ncol,
            3 + R->r, R->vnx);
    pm_csv_free(&t);
    return;
  }
  R->vn = t.nrow;
  R->vis = (double*)malloc(sizeof(double) * t.nrow * t.ncol);
  memcpy(R->vis, t.data, sizeof(double) * t.nrow * t.ncol);
  R->vpos = (double*)calloc(3 * (size_t)t.nrow, sizeof(double));
  pm_csv_free(&t);
  const char* ribs = pm_text(c, "visual_ribs");
  if (ribs && !c->err[0]) {
    double v[512];
    int n = 0;
    const char* s = ribs;
    while (*s && n < 512) {
      char* end;
      double x = strtod(s, &end);
      if (end == s) break;
      v[n++] = x;
      s = end;
    }
    if (n < 4) {
      pm_fail(c, "visual_ribs='%s' needs rows then three half sizes", ribs);
      return;
    }
    R->nrib = n - 3;
    R->rib_rows = (int*)malloc(sizeof(int) * R->nrib);
    for (int k = 0; k < R->nrib; k++) {
      R->rib_rows[k] = (int)v[k];
      if (v[k] != R->rib_rows[k] || v[k] < 0 || R->rib_rows[k] >= R->vn / R->vnx) {
        pm_fail(c, "visual_ribs: row %g is not a row of the visual grid", v[k]);
      }
    }
    memcpy(R->rib_half, v + R->nrib, sizeof(double) * 3);
  }
}

static int read_table(pmConfig* c, pmRom* R) {
  const char* name = pm_text(c, "table");
  if (!name) return 0;
  pmCsv t;
  if (!pm_table_csv(c, "table", name, &t)) return 0;
  int nt = R->r * (R->r + 1) / 2;
  R->ncol = 2 * nt + R->r * R->nm + 1;
  if (t.ncol != R->ncol + 2 || t.nrow < 4 || t.nrow % 2) {
    pm_fail(c, "table: %d x %d, needs an even number >= 4 of rows and %d columns (rank %d, %d modes)",
            t.nrow, t.ncol, R->ncol + 2, R->r, R->nm);
    pm_csv_free(&t);
    return 0;
  }
  R->nnode = t.nrow / 2;
  R->xp = (double*)malloc(sizeof(double) * R->nnode);
  R->val = (double*)malloc(sizeof(double) * R->nnode * R->ncol);
  R->slo = (double*)malloc(sizeof(double) * R->nnode * R->ncol);
  for (int k = 0; k < R->nnode && !c->err[0]; k++) {
    const double* rv = t.data + (size_t)(2 * k) * t.ncol;
    const double* rs = rv + t.ncol;
    if (rv[1] != 0.0 || rs[1] != 1.0 || rs[0] != rv[0] || (k && !(rv[0] > R->xp[k - 1]))) {
      pm_fail(c, "table: rows %d-%d must be the value (slope 0) and derivative (slope 1) rows of one "
              "pitch node, pitches increasing", 2 * k + 2, 2 * k + 3);
      break;
    }
    R->xp[k] = rv[0];
    memcpy(R->val + (size_t)k * R->ncol, rv + 2, sizeof(double) * R->ncol);
    memcpy(R->slo + (size_t)k * R->ncol, rs + 2, sizeof(double) * R->ncol);
  }
  pm_csv_free(&t);
  return !c->err[0];
}

static pmRom* rom_create(const mjModel* m, int instance, char* err) {
  pmConfig c;
  pm_config_init(&c, m, instance, &kContract);
  pmRom* R = (pmRom*)calloc(1, sizeof(pmRom));
  R->r = (int)pm_number(&c, "rank");
  R->nm = (int)pm_number(&c, "n_modes");
  R->ncell = (int)pm_number(&c, "n_cells");
  R->c = pm_number(&c, "stretch_c");
  R->p_default = pm_number(&c, "pressure");
  R->tol = pm_number(&c, "newton_tol");
  R->max_iter = (int)pm_number(&c, "max_iter");
  const char* ten = pm_text(&c, "tendon");
  if (!c.err[0]) {
    R->tendon = mj_name2id(m, mjOBJ_TENDON, ten);
    if (R->tendon < 0) pm_fail(&c, "tendon: no tendon named '%s'", ten);
  }
  if (!c.err[0]) read_table(&c, R);
  if (!c.err[0]) read_visual(&c, m, R);
  if (c.err[0]) {
    snprintf(err, PM_ERRLEN, "%s", c.err);
    rom_free(R);
    return NULL;
  }
  int r = R->r;
  R->v = (double*)calloc(R->ncol, sizeof(double));
  R->dv = (double*)calloc(R->ncol, sizeof(double));
  R->A = (double*)calloc(r * r, sizeof(double));
  R->G = (double*)calloc(r * r, sizeof(double));
  R->H = (double*)calloc(r * r, sizeof(double));
  R->ga = (double*)calloc(r, sizeof(double));
  R->g = (double*)calloc(r, sizeof(double));
  R->a = (double*)calloc(r, sizeof(double));
  return R;
}

static int rom_nstate(const mjModel* m, int instance) {
  pmConfig c;
  pm_config_init(&c, m, instance, &kContract);
  int r = (int)pm_number(&c, "rank");
  int nm = (int)pm_number(&c, "n_modes");
  return c.err[0] ? 0 : nm + r + ROM_NDIAG;
}

static int rom_init(const mjModel* m, mjData* d, int instance) {
  char err[PM_ERRLEN];
  pmRom* R = rom_create(m, instance, err);
  if (!R) {
    mju_warning("%s", err);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)R;
  return 0;
}

static void rom_destroy(mjData* d, int instance) {
  rom_free((pmRom*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void rom_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  pmRom* R = (pmRom*)plugin_data;
  int n = rom_nstate(m, instance);
  for (int i = 0; i < n; i++) plugin_state[i] = 0.0;
  if (R) plugin_state[0] = R->p_default;
}

// cubic Hermite interpolation of every column at x (skin_rom.hermite: the same operations);
// outside the nodes the end's tangent line
static void hermite(pmRom* R, double x) {
  int n = R->nnode, k = 0;
  if (x < R->xp[0] || x > R->xp[n - 1]) {   // outside the nodes: the end's tangent line
    int e = x < R->xp[0] ? 0 : n - 1;
    const double *ve = R->val + (size_t)e * R->ncol, *se = R->slo + (size_t)e * R->ncol;
    for (int j = 0; j < R->ncol; j++) {
      R->v[j] = ve[j] + se[j] * (x - R->xp[e]);
      R->dv[j] = se[j];
    }
    return;
  }
  while (k < n - 2 && x >= R->xp[k + 1]) k++;
  double h = R->xp[k + 1] - R->xp[k];
  double t = (x - R->xp[k]) / h;
  double t2 = t * t;
  double t3 = t2 * t;
  double h00 = 2.0 * t3 - 3.0 * t2 + 1.0, h10 = t3 - 2.0 * t2 + t, h01 = -2.0 * t3 + 3.0 * t2, h11 = t3 - t2;
  double d00 = (6.0 * t2 - 6.0 * t) / h, d10 = 3.0 * t2 - 4.0 * t + 1.0, d01 = (-6.0 * t2 + 6.0 * t) / h,
         d11 = 3.0 * t2 - 2.0 * t;
  double a10 = h10 * h, a11 = h11 * h;
  const double *v0 = R->val + (size_t)k * R->ncol, *v1 = v0 + R->ncol;
  const double *s0 = R->slo + (size_t)k * R->ncol, *s1 = s0 + R->ncol;
  for (int j = 0; j < R->ncol; j++) {
    R->v[j] = h00 * v0[j] + a10 * s0[j] + h01 * v1[j] + a11 * s1[j];
    R->dv[j] = d00 * v0[j] + d10 * s0[j] + d01 * v1[j] + d11 * s1[j];
  }
}

// the symmetric r x r matrix whose upper triangle (row major, numpy's triu_indices) is u
static void unpack(int r, const double* u, double* M) {
  int k = 0;
  for (int i = 0; i < r; i++) {
    for (int j = i; j < r; j++, k++) {
      M[i * r + j] = u[k];
      M[j * r + i] = u[k];
    }
  }
}

// a^T M a with M symmetric given by its upper triangle u
static double quad_upper(int r, const double* u, const double* a) {
  double s = 0.0;
  int k = 0;
  for (int i = 0; i < r; i++) {
    double acc = 0.0;
    for (int j = i; j < r; j++, k++) acc += (j == i ? 1.0 : 2.0) * u[k] * a[j];
    s += a[i] * acc;
  }
  return s;
}

// solves H x = g in place (x in g) by Cholesky (H overwritten); 0 if H is not positive definite
static int cholesky_solve(int r, double* H, double* g) {
  for (int j = 0; j < r; j++) {
    double s = H[j * r + j];
    for (int k = 0; k < j; k++) s -= H[j * r + k] * H[j * r + k];
    if (!(s > 0.0)) return 0;
    double l = sqrt(s);
    H[j * r + j] = l;
    for (int i = j + 1; i < r; i++) {
      double t = H[i * r + j];
      for (int k = 0; k < j; k++) t -= H[i * r + k] * H[j * r + k];
      H[i * r + j] = t / l;
    }
  }
  for (int i = 0; i < r; i++) {
    double t = g[i];
    for (int k = 0; k < i; k++) t -= H[i * r + k] * g[k];
    g[i] = t / H[i * r + i];
  }
  for (int i = r - 1; i >= 0; i--) {
    double t = g[i];
    for (int k = i + 1; k < r; k++) t -= H[k * r + i] * g[k];
    g[i] = t / H[i * r + i];
  }
  return 1;
}

static double mat_vec_dot(int r, const double* M, const double* a, double* out) {
  double s = 0.0;
  for (int i = 0; i < r; i++) {
    double acc = 0.0;
    for (int j = 0; j < r; j++) acc += M[i * r + j] * a[j];
    out[i] = acc;
    s += a[i] * acc;
  }
  return s;
}

// Newton on dPi/da = 0 at the interpolated matrices (R->v), from R->a; the diagnostics in R->diag
static void newton(pmRom* R, const double* pm) {
  int r = R->r, nt = r * (r + 1) / 2;
  unpack(r, R->v, R->A);
  unpack(r, R->v + nt, R->G);
  const double* B = R->v + 2 * nt;
  double n_t = R->v[R->ncol - 1];
  int it = 0, ok = 0;
  double upd = 0.0;
  for (it = 1; it <= R->max_iter; it++) {
    double q = 0.5 * mat_vec_dot(r, R->G, R->a, R->ga);
    double neff = n_t + R->c * q;
    for (int i = 0; i < r; i++) {
      double acc = 0.0, b = 0.0;
      for (int j = 0; j < r; j++) acc += R->A[i * r + j] * R->a[j];
      for (int mm = 0; mm < R->nm; mm++) b += B[i * R->nm + mm] * pm[mm];
      R->g[i] = acc + neff * R->ga[i] - b;
      for (int j = 0; j < r; j++) {
        R->H[i * r + j] = R->A[i * r + j] + neff * R->G[i * r + j] + R->c * R->ga[i] * R->ga[j];
      }
    }
    if (!cholesky_solve(r, R->H, R->g)) break;
    double amax = 0.0;
    upd = 0.0;
    for (int i = 0; i < r; i++) {
      R->a[i] -= R->g[i];
      upd = fmax(upd, fabs(R->g[i]));
      amax = fmax(amax, fabs(R->a[i]));
    }
    if (upd <= R->tol * fmax(amax, 1e-300)) {
      ok = 1;
      break;
    }
  }
  R->diag[0] = it > R->max_iter ? R->max_iter : it;
  R->diag[1] = upd;
  R->diag[2] = ok ? 0.0 : 1.0;
}

// dPi/dL at the solved a (the envelope theorem: the interpolated derivatives at fixed a)
static double end_pull(pmRom* R, const double* pm) {
  int r = R->r, nt = r * (r + 1) / 2;
  double q = 0.5 * mat_vec_dot(r, R->G, R->a, R->ga);
  double n_t = R->v[R->ncol - 1], dn = R->dv[R->ncol - 1];
  double qa = 0.5 * quad_upper(r, R->dv, R->a);
  double qg = 0.5 * quad_upper(r, R->dv + nt, R->a);
  const double* dB = R->dv + 2 * nt;
  double work = 0.0;
  for (int i = 0; i < r; i++) {
    double b = 0.0;
    for (int mm = 0; mm < R->nm; mm++) b += dB[i * R->nm + mm] * pm[mm];
    work += b * R->a[i];
  }
  double dpi = qa + dn * q + (n_t + R->c * q) * qg - work;
  return dpi / R->ncell;
}

static void rom_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  pmRom* R = (pmRom*)d->plugin_data[instance];
  if (!R) return;
  const mjtNum* st = d->plugin_state + m->plugin_stateadr[instance];
  const double* pm = st;
  memcpy(R->a, st + R->nm, sizeof(double) * R->r);
  double p = d->ten_length[R->tendon] / R->ncell;
  hermite(R, p);
  newton(R, pm);
  double f = end_pull(R, pm);
  R->diag[3] = f;
  int t = R->tendon;
  int adr = m->ten_J_rowadr[t], nnz = m->ten_J_rownnz[t];
  for (int k = 0; k < nnz; k++) d->qfrc_passive[m->ten_J_colind[adr + k]] -= f * d->ten_J[adr + k];
}

// after the step: the solved a as the next solve's start, and the diagnostics
static void rom_advance(const mjModel* m, mjData* d, int instance) {
  pmRom* R = (pmRom*)d->plugin_data[instance];
  if (!R) return;
  mjtNum* st = d->plugin_state + m->plugin_stateadr[instance];
  memcpy(st + R->nm, R->a, sizeof(double) * R->r);
  memcpy(st + R->nm + R->r, R->diag, sizeof(double) * ROM_NDIAG);
}

static int add_geom(mjvScene* scn, int type, const mjtNum size[3], const mjtNum pos[3], const float rgba[4]) {
  if (scn->ngeom >= scn->maxgeom) return 0;
  mjvGeom* g = scn->geoms + scn->ngeom++;
  mjtNum mat[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  mjv_initGeom(g, type, size, pos, mat, rgba);
  g->category = mjCAT_DECOR;
  return 1;
}

static void add_line(mjvScene* scn, const mjtNum* a, const mjtNum* b, const float rgba[4]) {
  mjtNum zero[3] = {0, 0, 0};
  if (!add_geom(scn, mjGEOM_LINE, zero, zero, rgba)) return;
  mjv_connector(scn->geoms + scn->ngeom - 1, mjGEOM_LINE, 2.0, a, b);
}

// the deformed FMC as the grid's chordwise and spanwise lines, the ribs as boxes, at the last
// solve's a (plugin_state) and the current span; deflections x visual_scale
static void rom_visualize(const mjModel* m, mjData* d, const mjvOption* opt, mjvScene* scn, int instance) {
  pmRom* R = (pmRom*)d->plugin_data[instance];
  if (!R || !R->vn) return;
  const mjtNum* a = d->plugin_state + m->plugin_stateadr[instance] + R->nm;
  double p = d->ten_length[R->tendon] / R->ncell;
  const mjtNum* o = d->site_xpos + 3 * R->vsite;
  int nc = 3 + R->r;
  for (int i = 0; i < R->vn; i++) {
    const double* row = R->vis + (size_t)i * nc;
    double w = 0.0;
    for (int k = 0; k < R->r; k++) w += row[3 + k] * a[k];
    R->vpos[3 * i] = o[0] + row[0];
    R->vpos[3 * i + 1] = o[1] + row[1] + row[2] * (p - R->vpref);
    R->vpos[3 * i + 2] = o[2] + R->vz - R->vscale * w;
  }
  const float fmc[4] = {0.85f, 0.75f, 0.35f, 1.0f}, rib[4] = {0.55f, 0.55f, 0.6f, 1.0f};
  int ny = R->vn / R->vnx;
  for (int j = 0; j < ny; j++) {
    for (int i = 0; i < R->vnx; i++) {
      const mjtNum* x = R->vpos + 3 * (j * R->vnx + i);
      if (i + 1 < R->vnx) add_line(scn, x, x + 3, fmc);
      if (j + 1 < ny) add_line(scn, x, x + 3 * R->vnx, fmc);
    }
  }
  for (int k = 0; k < R->nrib; k++) {
    const mjtNum* x = R->vpos + 3 * (R->rib_rows[k] * R->vnx + R->vnx / 2);
    mjtNum pos[3] = {o[0], x[1], x[2] - R->rib_half[2]};
    add_geom(scn, mjGEOM_BOX, R->rib_half, pos, rib);
  }
}

void pm_register_skinrom(void) {
  const char* const* names = pm_contract_add(&kContract);
  if (mjp_getPlugin(PLUGIN_NAME, NULL)) {
    return;
  }
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = PLUGIN_NAME;
  plugin.capabilityflags |= mjPLUGIN_PASSIVE;
  plugin.nattribute = kContract.nattr;
  plugin.attributes = names;
  plugin.nstate = rom_nstate;
  plugin.init = rom_init;
  plugin.destroy = rom_destroy;
  plugin.reset = rom_reset;
  plugin.compute = rom_compute;
  plugin.advance = rom_advance;
  plugin.visualize = rom_visualize;
  mjp_registerPlugin(&plugin);
}
