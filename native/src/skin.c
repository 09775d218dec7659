// pammorph.skin: the out-of-plane forces of the morphing skin as a MuJoCo passive-force plugin
// (thesis §3.4; the model of pammorph_mj/models/skin_sample.py, the numpy reference of
// pammorph_mj/physics/plate.py).
//
// Two forces, added to qfrc_passive in mj_passive:
//
// 1. A linear elastic operator on generalised coordinates u (the listed joints' qpos - qpos0):
//    f = -K(p) u, with K a sum of sparse terms, each scaled by the current rib pitch p:
//
//        K(p) = sum_e (p / p_ref)^x_e [N(p) / N_ref]^t_e K_e
//
//    x_e the term's pitch exponent, t_e in {0, 1} marks the terms proportional to the FMC's
//    spanwise tension N(p) = n0 + k_n (p / p_rest - 1). The orthotropic FD plate operator splits
//    into hy^1 (D11 w_xx^2), hy^0 (the Skin #2 rods), hy^-1 (D12, D66), hy^-3 (D22 w_yy^2); the
//    membrane stiffening into N hy^-1; the stringers' Hermite beams into L^-3, L^-2, L^-1
//    (pammorph_mj.models.skin_operator writes them). p = |y_last - y_first| / n_cells of two
//    named bodies (the first and last ribs); without them p = p_ref (a fixed geometry).
// 2. The follower pressure on the flex's current triangles: triangle t carries
//    -P_t * (area vector) / 3 on each of its vertices (physics.plate.pressure_vertex_forces),
//    mapped to generalised forces through the vertices' bodies (a point force on the body,
//    summed to the tree root as spatial forces about the tree's subtree COM and projected on
//    cdof: O(nbody + nv), no per-vertex Jacobian).
//
// Input: the pressures P_t (Pa, one per flex element) are this instance's plugin_state (nstate =
// `ntriangle`). They are an input, not integrated (the plugin has no advance): the caller writes
// them between steps. plugin_state is part of mjSTATE_PLUGIN (so of mjSTATE_FULLPHYSICS):
// mj_getState/mj_setState, mujoco.rollout's initial state and every simulation of a
// mujoco.batch.Batch (its own MjData) carry their own pressure field; mj_resetData sets it to
// the `pressure` attribute.
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "common.h"
#include "plugins.h"
#include "skin.h"

#define PLUGIN_NAME "pammorph.skin"
// The contract (native/README.md is rendered from it).
static const pmAttr kAttrs[] = {
  PM_TABLE("operator", "", "the K_e triplets, CSV term,row,col,value (any order)"),
  PM_TABLE("joints", "", "the unknowns u: one slide or hinge joint name a line (required with operator)"),
  PM_TEXT("exponents", "", "x_e: one pitch exponent per term, space-separated (1-16; required with operator)"),
  PM_TEXT("tension_terms", "", "t_e: 0 or 1 per term, 1 for the terms scaled by N(p) (required with operator)"),
  PM_NUMBER("pitch_ref", NULL, "0", "1", "(]", "m", "pitch the K_e were built at (required with operator)"),
  PM_NUMBER("pitch_rest", "pitch_ref", "0", "1", "(]", "m", "pitch at strain 0"),
  PM_NUMBER("n_cells", "1", "1", "1000", "[]", "", "cells between the pitch bodies"),
  PM_TEXT("pitch_body_first", "", "first rib body: p = |y_last - y_first| / n_cells (absent: p = pitch_ref)"),
  PM_TEXT("pitch_body_last", "", "last rib body"),
  PM_NUMBER("tension_n0", "0", "-1e6", "1e6", "[]", "N/m", "FMC tension at the rest pitch, N(p) = n0 + k (p / pitch_rest - 1)"),
  PM_NUMBER("tension_k", "0", "-1e7", "1e7", "[]", "N/m", "FMC tension rate k"),
  PM_NUMBER("tension_ref", "1", "0", "1e7", "(]", "N/m", "tension N_ref the tension terms were built at"),
  PM_TEXT("flex", "", "the 2-D flex carrying the follower pressure"),
  PM_NUMBER("ntriangle", "0", "0", "1e7", "[]", "", "the flex's element count (= plugin_state size)"),
  PM_NUMBER("pressure", "0", "-1e7", "1e7", "[]", "Pa", "pressure P_t of every triangle at reset"),
  PM_NUMBER("pitch_reaction", "0", "0", "1", "[]", "", "1: geometrically nonlinear membrane, in-plane reaction on the pitch bodies"),
  PM_NUMBER("fmc_width", "0", "0", "100", "[]", "m", "FMC width w (needed by pitch_reaction)"),
  // the quasi-static projection (skin_qs.c)
  PM_NUMBER("quasi_static_tol", "0", "0", "1e-3", "[]", "m", "largest Newton update at convergence; > 0 projects the unknowns to their static equilibrium after every step"),
  PM_NUMBER("quasi_static_max_iter", "30", "1", "1000", "[]", "", "Newton iterations before the projection is reported as failed"),
  PM_NUMBER("tangent_pitch_step", "0.02", "0", "1", "(]", "", "relative pitch step of the cached tangent's buckets"),
  PM_TEXT("chain", "", "rib chain tension: 'preload_N stiffness_N_m first_unknown count'"),
};

static const pmStateRow kState[] = {
  {"plugin_state", "ntriangle", "", "pressure P_t on each flex triangle, Pa (an input, never integrated)", "pressure"},
  {"plugin_state", "4", "quasi_static_tol > 0", "the last projection's Newton iterations, last update (m, rad), "
   "failed flag (1: not converged), exact-tangent factorizations", "0"},
};

static const pmContract kContract = {
  PLUGIN_NAME, "the skin's out-of-plane forces: elastic operator and follower pressure (passive)",
  kAttrs, (int)(sizeof(kAttrs) / sizeof(kAttrs[0])),
  kState, (int)(sizeof(kState) / sizeof(kState[0])),
};

static void skin_free(pmSkin* S) {
  if (!S) return;
  for (int e = 0; e < S->nterm; e++) {
    free(S->rowptr[e]);
    free(S->col[e]);
    free(S->val[e]);
  }
  pm_skin_qs_free(S);
  free(S->qadr);
  free(S->dadr);
  free(S->jnt);
  free(S->u);
  free(S->f);
  free(S->ft);
  free(S->cfrc);
  free(S->vx);
  free(S);
}

// reads "a b c" into out (at most max numbers); returns the count or -1
static int parse_list(const char* s, double* out, int max) {
  int n = 0;
  while (s && *s) {
    char* end;
    double x = strtod(s, &end);
    if (end == s) {
      while (*s == ' ' || *s == '\t' || *s == ',') s++;
      if (!*s) break;
      return -1;
    }
    if (n >= max || !isfinite(x)) return -1;
    out[n++] = x;
    s = end;
  }
  return n;
}

static int read_joints(pmConfig* c, const mjModel* m, const char* path, pmSkin* S) {
  FILE* fp = pm_table_open(c, "joints", path);
  if (!fp) {
    return 0;
  }
  char line[512];
  int cap = 64;
  S->qadr = (int*)malloc(sizeof(int) * cap);
  S->dadr = (int*)malloc(sizeof(int) * cap);
  S->jnt = (int*)malloc(sizeof(int) * cap);
  while (fgets(line, sizeof line, fp)) {
    size_t k = strcspn(line, "\r\n");
    line[k] = '\0';
    if (!line[0] || line[0] == '#') continue;
    int j = mj_name2id(m, mjOBJ_JOINT, line);
    if (j < 0) {
      pm_fail(c, "joints: no joint named '%s' (%s)", line, path);
      break;
    }
    if (m->jnt_type[j] != mjJNT_SLIDE && m->jnt_type[j] != mjJNT_HINGE) {
      pm_fail(c, "joints: '%s' must be a slide or a hinge", line);
      break;
    }
    if (S->n == cap) {
      cap *= 2;
      S->qadr = (int*)realloc(S->qadr, sizeof(int) * cap);
      S->dadr = (int*)realloc(S->dadr, sizeof(int) * cap);
      S->jnt = (int*)realloc(S->jnt, sizeof(int) * cap);
    }
    S->jnt[S->n] = j;
    S->qadr[S->n] = m->jnt_qposadr[j];
    S->dadr[S->n] = m->jnt_dofadr[j];
    S->n++;
  }
  fclose(fp);
  if (!c->err[0] && !S->n) pm_fail(c, "joints: '%s' lists no joint", path);
  return !c->err[0];
}

// operator CSV: term,row,col,value (rows sorted or not); builds one CSR per term
static int read_operator(pmConfig* c, const char* path, pmSkin* S) {
  pmCsv t;
  if (!pm_table_csv(c, "operator", path, &t)) {
    return 0;
  }
  if (t.ncol != 4) {
    pm_fail(c, "operator: '%s' needs 4 columns term,row,col,value, has %d", path, t.ncol);
    pm_csv_free(&t);
    return 0;
  }
  for (int e = 0; e < S->nterm; e++) {
    S->rowptr[e] = (int*)calloc(S->n + 1, sizeof(int));
  }
  for (int r = 0; r < t.nrow && !c->err[0]; r++) {
    const double* x = t.data + 4 * r;
    int e = (int)x[0], i = (int)x[1], j = (int)x[2];
    if (x[0] != e || e < 0 || e >= S->nterm) {
      pm_fail(c, "operator: row %d term=%g outside [0, %d)", r + 2, x[0], S->nterm);
    } else if (x[1] != i || x[2] != j || i < 0 || j < 0 || i >= S->n || j >= S->n) {
      pm_fail(c, "operator: row %d index (%g, %g) outside [0, %d)", r + 2, x[1], x[2], S->n);
    } else if (!isfinite(x[3])) {
      pm_fail(c, "operator: row %d value is not finite", r + 2);
    } else {
      S->rowptr[e][i + 1]++;
    }
  }
  if (!c->err[0]) {
    int* fill[PM_MAXTERM];
    for (int e = 0; e < S->nterm; e++) {
      for (int i = 0; i < S->n; i++) S->rowptr[e][i + 1] += S->rowptr[e][i];
      int nnz = S->rowptr[e][S->n];
      S->col[e] = (int*)malloc(sizeof(int) * (nnz ? nnz : 1));
      S->val[e] = (double*)malloc(sizeof(double) * (nnz ? nnz : 1));
      fill[e] = (int*)malloc(sizeof(int) * S->n);
      memcpy(fill[e], S->rowptr[e], sizeof(int) * S->n);
    }
    for (int r = 0; r < t.nrow; r++) {
      const double* x = t.data + 4 * r;
      int e = (int)x[0], i = (int)x[1];
      int k = fill[e][i]++;
      S->col[e][k] = (int)x[2];
      S->val[e][k] = x[3];
    }
    for (int e = 0; e < S->nterm; e++) free(fill[e]);
  }
  pm_csv_free(&t);
  return !c->err[0];
}

// the quasi-static projection's attributes (needs the operator): quasi_static_tol > 0 turns it on
static void read_quasi_static(pmConfig* c, const mjModel* m, pmSkin* S) {
  pmSkinQs* Q = &S->qs;
  Q->tol = pm_number(c, "quasi_static_tol");
  Q->max_iter = (int)pm_number(c, "quasi_static_max_iter");
  double step = pm_number(c, "tangent_pitch_step");
  Q->log_step = log1p(step);
  Q->on = Q->tol > 0.0;
  const char* chain = pm_text(c, "chain");
  if (chain && !c->err[0]) {
    double v[4];
    if (parse_list(chain, v, 4) != 4 || v[2] != (int)v[2] || v[3] != (int)v[3] || v[2] < 0 || v[3] < 1) {
      pm_fail(c, "attribute chain='%s' must be 'preload_N stiffness_N_m first_unknown count'", chain);
    } else {
      Q->chain_f0 = v[0];
      Q->chain_k = v[1];
      Q->chain_first = (int)v[2];
      Q->chain_count = (int)v[3];
    }
  }
  if (!c->err[0] && Q->on) {
    char err[PM_ERRLEN];
    if (!pm_skin_qs_setup(S, m, err, PM_ERRLEN)) pm_fail(c, "%s", err);
  }
}

// the operator's terms: each term's pitch exponent and whether it scales with the tension
static void read_terms(pmConfig* c, const char* ex, const char* te, pmSkin* S) {
  double tt[PM_MAXTERM];
  S->nterm = parse_list(ex, S->expo, PM_MAXTERM);
  int nt = parse_list(te, tt, PM_MAXTERM);
  if (S->nterm < 1) {
    pm_fail(c, "attribute exponents='%s' must list 1 to %d numbers", ex, PM_MAXTERM);
    S->nterm = 0;
  } else if (nt != S->nterm) {
    pm_fail(c, "attribute tension_terms='%s' must list %d values 0 or 1", te, S->nterm);
  } else {
    for (int e = 0; e < nt; e++) {
      if (tt[e] != 0.0 && tt[e] != 1.0) pm_fail(c, "attribute tension_terms: %g is not 0 or 1", tt[e]);
      S->tens[e] = (int)tt[e];
    }
  }
}

static pmSkin* skin_create(const mjModel* m, int instance, char* err) {
  pmConfig c;
  pm_config_init(&c, m, instance, &kContract);
  pmSkin* S = (pmSkin*)calloc(1, sizeof(pmSkin));
  S->nbody = m->nbody;
  S->flex = -1;
  S->body_first = S->body_last = -1;
  const char* op = pm_text(&c, "operator");
  if (op) {
    const char* joints = pm_text(&c, "joints");
    const char* ex = pm_text(&c, "exponents");
    const char* te = pm_text(&c, "tension_terms");
    if (!joints || !ex || !te) {
      pm_fail(&c, "attributes joints, exponents and tension_terms are required with operator");
    }
    if (!c.err[0]) read_terms(&c, ex, te, S);
    S->pitch_ref = pm_number(&c, "pitch_ref");
    S->pitch_rest = pm_number(&c, "pitch_rest");
    S->ncell = (int)pm_number(&c, "n_cells");
    S->n0 = pm_number(&c, "tension_n0");
    S->kn = pm_number(&c, "tension_k");
    S->nref = pm_number(&c, "tension_ref");
    const char* b1 = pm_text(&c, "pitch_body_first");
    const char* b2 = pm_text(&c, "pitch_body_last");
    if (!c.err[0] && (b1 || b2)) {
      S->body_first = b1 ? mj_name2id(m, mjOBJ_BODY, b1) : -1;
      S->body_last = b2 ? mj_name2id(m, mjOBJ_BODY, b2) : -1;
      if (S->body_first < 0 || S->body_last < 0) {
        pm_fail(&c, "pitch_body_first/pitch_body_last: both must name bodies ('%s', '%s')",
                b1 ? b1 : "", b2 ? b2 : "");
      }
    }
    if (!c.err[0]) read_joints(&c, m, joints, S);
    if (!c.err[0]) read_operator(&c, op, S);
    S->pitch_reaction = (int)pm_number(&c, "pitch_reaction");
    if (!c.err[0] && S->pitch_reaction && S->body_first < 0) {
      pm_fail(&c, "pitch_reaction=1 needs pitch_body_first and pitch_body_last");
    }
    double width = pm_number(&c, "fmc_width");
    if (!c.err[0] && S->pitch_reaction && !(width > 0.0)) pm_fail(&c, "pitch_reaction=1 needs fmc_width > 0");
    if (!c.err[0] && S->pitch_reaction) S->stretch_c = S->kn / (width * S->ncell * S->pitch_rest);
    if (!c.err[0]) read_quasi_static(&c, m, S);
    S->ft = (double*)calloc(S->n ? S->n : 1, sizeof(double));
    S->u = (double*)calloc(S->n ? S->n : 1, sizeof(double));
    S->f = (double*)calloc(S->n ? S->n : 1, sizeof(double));
  }
  const char* fl = pm_text(&c, "flex");
  S->ntri = (int)pm_number(&c, "ntriangle");
  S->p_default = pm_number(&c, "pressure");
  if (!c.err[0] && fl) {
    S->flex = mj_name2id(m, mjOBJ_FLEX, fl);
    if (S->flex < 0) {
      pm_fail(&c, "flex: no flex named '%s'", fl);
    } else if (m->flex_dim[S->flex] != 2) {
      pm_fail(&c, "flex '%s' must be 2-D (triangles)", fl);
    } else if (m->flex_elemnum[S->flex] != S->ntri) {
      pm_fail(&c, "ntriangle=%d but flex '%s' has %d elements", S->ntri, fl, m->flex_elemnum[S->flex]);
    }
  } else if (!c.err[0] && S->ntri) {
    pm_fail(&c, "ntriangle=%d needs a flex", S->ntri);
  }
  if (!c.err[0] && !op && S->flex < 0) pm_fail(&c, "neither an operator nor a flex: nothing to do");
  S->cfrc = (double*)calloc(6 * (size_t)m->nbody, sizeof(double));
  if (!c.err[0] && S->flex >= 0) {
    if (m->flex_interp[S->flex]) pm_fail(&c, "flex '%s': interpolated flexes are not supported", fl);
    S->vx = (double*)calloc(3 * (size_t)m->flex_vertnum[S->flex], sizeof(double));
  }
  if (c.err[0]) {
    snprintf(err, PM_ERRLEN, "%s", c.err);
    skin_free(S);
    return NULL;
  }
  return S;
}

static int skin_nstate(const mjModel* m, int instance) {
  pmConfig c;
  pm_config_init(&c, m, instance, &kContract);
  int n = (int)pm_number(&c, "ntriangle");
  int qs = pm_number(&c, "quasi_static_tol") > 0.0;
  return c.err[0] ? 0 : n + (qs ? PM_QS_NSTATE : 0);
}

static int skin_init(const mjModel* m, mjData* d, int instance) {
  char err[PM_ERRLEN];
  pmSkin* S = skin_create(m, instance, err);
  if (!S) {
    mju_warning("%s", err);
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)S;
  return 0;
}

static void skin_destroy(mjData* d, int instance) {
  skin_free((pmSkin*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void skin_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  pmSkin* S = (pmSkin*)plugin_data;
  int n = skin_nstate(m, instance);
  int ntri = S ? S->ntri : n;
  double p = S ? S->p_default : 0.0;
  for (int i = 0; i < n; i++) plugin_state[i] = i < ntri ? p : 0.0;
}

// the current rib pitch (m): the spanwise distance of the two pitch bodies over n_cells
double pm_skin_pitch(const mjModel* m, const mjData* d, const pmSkin* S) {
  if (S->body_first < 0) return S->pitch_ref;
  return fabs(d->xpos[3 * S->body_last + 1] - d->xpos[3 * S->body_first + 1]) / S->ncell;
}

// adds the point force f (world) at the point pt of body to the spatial-force accumulator cf
static void add_point_force(const mjModel* m, const mjData* d, double* cf, int body, const mjtNum* pt,
                            const double f[3]) {
  if (body == 0) return;  // on the world: reacted by the fixture
  const mjtNum* com = d->subtree_com + 3 * m->body_rootid[body];
  double r[3] = {pt[0] - com[0], pt[1] - com[1], pt[2] - com[2]};
  double* s = cf + 6 * body;
  s[0] += r[1] * f[2] - r[2] * f[1];
  s[1] += r[2] * f[0] - r[0] * f[2];
  s[2] += r[0] * f[1] - r[1] * f[0];
  s[3] += f[0];
  s[4] += f[1];
  s[5] += f[2];
}

// f = -K(p) u on the joints. With pitch_reaction the membrane is geometrically nonlinear and the
// forces are the gradient of one energy:
//   E = sum_{e untensioned} s_e u^T K_e u / 2 + N(p) Q + c Q^2 / 2,   Q = sum_{e tensioned} (g_e / N_ref) u^T K_e u / 2
// Q = w x (the FMC's arc length over the projected span), so N(p) + c Q (c = k_n / (w n p_rest))
// is the FMC's tension from its stretched length along the sagged surface (the tendons carry
// its projected part). The tensioned terms' z-force uses that tension; the pitch bodies carry
// -dE/dp / n_cells along the span (dp/dy_last = sign / n_cells): dE/dp = sum s_e' u^T K_e u / 2 +
// N'(p) Q + (N + c Q) dQ/dp, the hy^x scalings in s_e' and dQ/dp = sum x_e Q_e / p.
// Returns 1 if it wrote into cf.
static int apply_operator(const mjModel* m, mjData* d, pmSkin* S, double* cf) {
  double p = pm_skin_pitch(m, d, S);
  double ratio = p / S->pitch_ref;
  double tension = S->n0 + S->kn * (p / S->pitch_rest - 1.0);
  double dtension = S->kn / S->pitch_rest;
  double de_dp = 0.0, q = 0.0, dq = 0.0;
  int nl = S->pitch_reaction;
  for (int i = 0; i < S->n; i++) {
    S->u[i] = d->qpos[S->qadr[i]] - m->qpos0[S->qadr[i]];
    S->f[i] = 0.0;
    S->ft[i] = 0.0;
  }
  for (int e = 0; e < S->nterm; e++) {
    double g = pow(ratio, S->expo[e]);
    int tens = S->tens[e];
    // tensioned terms: into ft with g / N_ref (the tension multiplies after the loop) when
    // nonlinear, else s = g N / N_ref directly
    double s = tens ? (nl ? g / S->nref : g * tension / S->nref) : g;
    double* out = (tens && nl) ? S->ft : S->f;
    const int* rp = S->rowptr[e];
    const int* cl = S->col[e];
    const double* v = S->val[e];
    double uku = 0.0;
    for (int i = 0; i < S->n; i++) {
      double acc = 0.0;
      for (int k = rp[i]; k < rp[i + 1]; k++) acc += v[k] * S->u[cl[k]];
      out[i] += s * acc;
      uku += S->u[i] * acc;
    }
    if (!nl) continue;
    if (tens) {
      q += 0.5 * s * uku;
      dq += 0.5 * s * S->expo[e] / p * uku;
    } else {
      de_dp += 0.5 * s * S->expo[e] / p * uku;
    }
  }
  if (nl) {
    double neff = tension + S->stretch_c * q;
    for (int i = 0; i < S->n; i++) S->f[i] += neff * S->ft[i];
    de_dp += dtension * q + neff * dq;
  }
  for (int i = 0; i < S->n; i++) d->qfrc_passive[S->dadr[i]] -= S->f[i];
  if (!nl || de_dp == 0.0) return 0;
  double dy = d->xpos[3 * S->body_last + 1] - d->xpos[3 * S->body_first + 1];
  double fy = -de_dp * (dy >= 0.0 ? 1.0 : -1.0) / S->ncell;
  double fl[3] = {0.0, fy, 0.0}, ff[3] = {0.0, -fy, 0.0};
  add_point_force(m, d, cf, S->body_last, d->xpos + 3 * S->body_last, fl);
  add_point_force(m, d, cf, S->body_first, d->xpos + 3 * S->body_first, ff);
  return 1;
}

// follower pressure: triangle t carries -P_t (area vector) / 3 on each vertex (into cf);
// returns 1 if any triangle is loaded
static int apply_pressure(const mjModel* m, mjData* d, int instance, pmSkin* S, double* cf) {
  const mjtNum* pr = d->plugin_state + m->plugin_stateadr[instance];
  int f = S->flex;
  int vadr = m->flex_vertadr[f];
  int eadr = m->flex_elemdataadr[f];
  const int* elem = m->flex_elem + eadr;
  // vertex positions from the vertex bodies' poses (as mj_flex computes flexvert_xpos), so the
  // forces need only mj_kinematics (pammorph_mj.models.cell_skin.QuasiStaticSkin evaluates
  // them without mj_flex)
  double* x = S->vx;
  for (int v = 0; v < m->flex_vertnum[f]; v++) {
    int b = m->flex_vertbodyid[vadr + v];
    const mjtNum* lv = m->flex_vert + 3 * (vadr + v);
    mju_mulMatVec3(x + 3 * v, d->xmat + 9 * b, lv);
    mju_addTo3(x + 3 * v, d->xpos + 3 * b);
  }
  int any = 0;
  for (int t = 0; t < S->ntri; t++) {
    double p = pr[t];
    if (p == 0.0) continue;
    any = 1;
    int iv[3] = {elem[3 * t], elem[3 * t + 1], elem[3 * t + 2]};   // flex-local vertex indices
    const mjtNum *a = x + 3 * iv[0], *b = x + 3 * iv[1], *c = x + 3 * iv[2];
    double e1[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]};
    double e2[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double area[3] = {0.5 * (e1[1] * e2[2] - e1[2] * e2[1]), 0.5 * (e1[2] * e2[0] - e1[0] * e2[2]),
                      0.5 * (e1[0] * e2[1] - e1[1] * e2[0])};
    double fv[3] = {-p * area[0] / 3.0, -p * area[1] / 3.0, -p * area[2] / 3.0};
    for (int k = 0; k < 3; k++) add_point_force(m, d, cf, m->flex_vertbodyid[vadr + iv[k]], x + 3 * iv[k], fv);
  }
  return any;
}

// the point forces in cf (spatial forces about each tree's subtree COM), summed from the
// leaves to the root (as mj_rne) and projected on cdof: O(nbody + nv), no per-point Jacobian
static void apply_spatial(const mjModel* m, mjData* d, double* cf) {
  for (int b = m->nbody - 1; b > 0; b--) {
    int parent = m->body_parentid[b];
    if (parent > 0) {
      for (int k = 0; k < 6; k++) cf[6 * parent + k] += cf[6 * b + k];
    }
  }
  for (int j = 0; j < m->nv; j++) {
    const double* s = cf + 6 * m->dof_bodyid[j];
    const mjtNum* cd = d->cdof + 6 * j;
    d->qfrc_passive[j] += cd[0] * s[0] + cd[1] * s[1] + cd[2] * s[2] + cd[3] * s[3] + cd[4] * s[4] +
                          cd[5] * s[5];
  }
}

static void skin_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  pmSkin* S = (pmSkin*)d->plugin_data[instance];
  if (!S) return;
  double* cf = S->cfrc;
  memset(cf, 0, sizeof(double) * 6 * (size_t)m->nbody);
  int any = 0;
  if (S->nterm) any |= apply_operator(m, d, S, cf);
  if (S->flex >= 0 && S->ntri) any |= apply_pressure(m, d, instance, S, cf);
  if (any) apply_spatial(m, d, cf);
}

// after the step's integration: the unknowns to their static equilibrium, their velocities to
// the quasi-static ones (v + dz / timestep)
static void skin_advance(const mjModel* m, mjData* d, int instance) {
  pmSkin* S = (pmSkin*)d->plugin_data[instance];
  if (!S || !S->qs.on) return;
  mjtNum* state = d->plugin_state + m->plugin_stateadr[instance] + S->ntri;
  pm_skin_qs_project(m, d, S, state, m->opt.timestep);
}

// Projects every quasi-static pammorph.skin instance of the model once (a state at rest: the
// velocities are kept), e.g. after a reset and before a run. Returns the number of instances
// that did not converge (their diagnostics are in plugin_state).
__attribute__((visibility("default"))) int pm_skin_project(const mjModel* m, mjData* d) {
  int failed = 0;
  const mjpPlugin* self = mjp_getPlugin(PLUGIN_NAME, NULL);
  for (int i = 0; i < m->nplugin; i++) {
    if (mjp_getPluginAtSlot(m->plugin[i]) != self) continue;
    pmSkin* S = (pmSkin*)d->plugin_data[i];
    if (!S || !S->qs.on) continue;
    mjtNum* state = d->plugin_state + m->plugin_stateadr[i] + S->ntri;
    failed += !pm_skin_qs_project(m, d, S, state, 0.0);
  }
  // the derived fields of the projected state
  mj_forward(m, d);
  return failed;
}

void pm_register_skin(void) {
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
  plugin.nstate = skin_nstate;
  plugin.init = skin_init;
  plugin.destroy = skin_destroy;
  plugin.reset = skin_reset;
  plugin.compute = skin_compute;
  plugin.advance = skin_advance;
  mjp_registerPlugin(&plugin);
}
