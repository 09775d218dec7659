// pammorph.skin's quasi-static projection: after every MuJoCo step (the plugin's advance) the
// operator's unknowns u (FMC vertex z, rib z and slope) are set to their static equilibrium at
// the step's in-plane state, r(u) = 0 with r = qfrc_passive - qfrc_bias on their dofs (MuJoCo's
// own forces: this plugin's operator and follower pressure, the joint stiffness, the rib
// tendons, gravity; the unknowns' velocities zero while r is evaluated).
//
// Newton with the operator's tangent H = K_0(p) + N K_t(p) + c (K_t u)(K_t u)^T + D + C(p):
// K_0, K_t the untensioned and per-unit-tension terms the plugin applies, D the joints' own
// stiffness, C the rib chain's string stiffness under the tendons' tension F(p) (the `chain`
// attribute). The sparse part B = H - c g g^T is factored as a banded LDL^T in reverse
// Cuthill-McKee order (O(n b^2), b the bandwidth: the grid's rows for a chordwise ordering), the
// rank-one membrane part by Sherman-Morrison. B is evaluated at the pitch bucket
// (tangent_pitch_step) with N at the bucket pitch, and kept while the pitch stays in it; a
// projection whose updates do not contract refactors the exact tangent for itself. The
// tangent sets the iteration count, not the answer (the residual is MuJoCo's). Every factor
// used is a function of the current state alone (the bucket's, or this projection's), so a
// simulation's result does not depend on its history: a Batch and a rollout equal the serial
// loop bit for bit.
//
// Any other linear bending operator plugs in through the operator file (terms of any sparsity,
// each with its pitch exponent): the ordering and the band follow its pattern.
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <stdint.h>
#include <stdio.h>

#include <mujoco/mujoco.h>

#include "skin.h"

// below this update (m) the Newton iteration keeps its tangent; an update larger than this
// fraction of the previous one refactors the exact tangent (as the Python solve did)
#define QS_CHORD_BELOW 2.0e-5
#define QS_CONTRACTION 0.3

// reverse Cuthill-McKee on the symmetric pattern given as adjacency lists (adjptr/adj)
static void rcm(int n, const int* adjptr, const int* adj, int* perm) {
  int* deg = (int*)malloc(sizeof(int) * n);
  char* seen = (char*)calloc(n, 1);
  for (int i = 0; i < n; i++) deg[i] = adjptr[i + 1] - adjptr[i];
  int head = 0, tail = 0;
  while (tail < n) {
    int start = -1;
    for (int i = 0; i < n; i++) {
      if (!seen[i] && (start < 0 || deg[i] < deg[start])) start = i;
    }
    seen[start] = 1;
    perm[tail++] = start;
    while (head < tail) {
      int v = perm[head++];
      int first = tail;
      for (int k = adjptr[v]; k < adjptr[v + 1]; k++) {
        int w = adj[k];
        if (!seen[w]) {
          seen[w] = 1;
          perm[tail++] = w;
        }
      }
      // the new neighbours by increasing degree (insertion sort: a handful each)
      for (int a = first + 1; a < tail; a++) {
        int w = perm[a], b = a - 1;
        while (b >= first && deg[perm[b]] > deg[w]) {
          perm[b + 1] = perm[b];
          b--;
        }
        perm[b + 1] = w;
      }
    }
  }
  for (int i = 0; i < n / 2; i++) {
    int t = perm[i];
    perm[i] = perm[n - 1 - i];
    perm[n - 1 - i] = t;
  }
  free(deg);
  free(seen);
}

// the pattern of every term and the chain as adjacency lists (no diagonal, duplicates kept)
static void pattern(const pmSkin* S, int** adjptr_out, int** adj_out) {
  const pmSkinQs* Q = &S->qs;
  int n = S->n;
  int* cnt = (int*)calloc(n + 1, sizeof(int));
  for (int pass = 0; pass < 2; pass++) {
    int* adj = pass ? *adj_out : NULL;
    int* fill = pass ? (int*)malloc(sizeof(int) * n) : NULL;
    if (pass) memcpy(fill, cnt, sizeof(int) * n);
    for (int e = 0; e < S->nterm; e++) {
      for (int i = 0; i < n; i++) {
        for (int k = S->rowptr[e][i]; k < S->rowptr[e][i + 1]; k++) {
          int j = S->col[e][k];
          if (j == i) continue;
          if (pass) adj[fill[i]++] = j; else cnt[i + 1]++;
        }
      }
    }
    for (int k = 0; k + 1 < Q->chain_count; k++) {
      int a = Q->chain_first + k, b = a + 1;
      if (pass) {
        adj[fill[a]++] = b;
        adj[fill[b]++] = a;
      } else {
        cnt[a + 1]++;
        cnt[b + 1]++;
      }
    }
    if (!pass) {
      for (int i = 0; i < n; i++) cnt[i + 1] += cnt[i];
      *adj_out = (int*)malloc(sizeof(int) * (cnt[n] ? cnt[n] : 1));
    }
    free(fill);
  }
  *adjptr_out = cnt;
}

int pm_skin_qs_setup(pmSkin* S, const mjModel* m, char* err, int errlen) {
  pmSkinQs* Q = &S->qs;
  int n = S->n;
  if (Q->chain_count && (Q->chain_first < 0 || Q->chain_first + Q->chain_count > n)) {
    snprintf(err, errlen, "chain: unknowns [%d, %d) outside the operator's %d", Q->chain_first,
             Q->chain_first + Q->chain_count, n);
    return 0;
  }
  int *adjptr, *adj;
  pattern(S, &adjptr, &adj);
  Q->perm = (int*)malloc(sizeof(int) * n);
  Q->iperm = (int*)malloc(sizeof(int) * n);
  rcm(n, adjptr, adj, Q->perm);
  for (int i = 0; i < n; i++) Q->iperm[Q->perm[i]] = i;
  Q->bw = 0;
  for (int i = 0; i < n; i++) {
    for (int k = adjptr[i]; k < adjptr[i + 1]; k++) {
      int w = abs(Q->iperm[i] - Q->iperm[adj[k]]);
      if (w > Q->bw) Q->bw = w;
    }
  }
  free(adjptr);
  free(adj);
  size_t nb = (size_t)n * (Q->bw + 1);
  Q->band = (double*)calloc(nb, sizeof(double));
  Q->band_x = (double*)calloc(nb, sizeof(double));
  double** vecs[] = {&Q->diag, &Q->diag_x, &Q->r, &Q->dz, &Q->g, &Q->y, &Q->z0, &Q->v0, &Q->tmp};
  for (size_t k = 0; k < sizeof vecs / sizeof vecs[0]; k++) *vecs[k] = (double*)calloc(n, sizeof(double));
  Q->have_bucket = 0;
  return 1;
}

void pm_skin_qs_free(pmSkin* S) {
  pmSkinQs* Q = &S->qs;
  double* bufs[] = {Q->band, Q->band_x, Q->diag, Q->diag_x, Q->r, Q->dz, Q->g, Q->y, Q->z0, Q->v0, Q->tmp};
  for (size_t k = 0; k < sizeof bufs / sizeof bufs[0]; k++) free(bufs[k]);
  free(Q->perm);
  free(Q->iperm);
}

// A(i, j) += v in the permuted lower band (i, j unknown indices in the operator's order)
static inline void band_add(pmSkinQs* Q, double* band, int i, int j, double v) {
  int a = Q->iperm[i], b = Q->iperm[j];
  if (a < b) return;   // symmetric: the lower triangle only
  band[(size_t)a * (Q->bw + 1) + (a - b)] += v;
}

// B = K_0(p) + N K_t(p) + D + C(p) into band (lower, permuted)
static void assemble(const mjModel* m, pmSkin* S, double p, double tension, double* band) {
  pmSkinQs* Q = &S->qs;
  int n = S->n;
  memset(band, 0, sizeof(double) * (size_t)n * (Q->bw + 1));
  double ratio = p / S->pitch_ref;
  for (int e = 0; e < S->nterm; e++) {
    double g = pow(ratio, S->expo[e]);
    double s = S->tens[e] ? g * tension / S->nref : g;
    for (int i = 0; i < n; i++) {
      for (int k = S->rowptr[e][i]; k < S->rowptr[e][i + 1]; k++) band_add(Q, band, i, S->col[e][k], s * S->val[e][k]);
    }
  }
  for (int i = 0; i < n; i++) band_add(Q, band, i, i, m->jnt_stiffness[S->jnt[i]]);
  if (Q->chain_count) {
    double t = (Q->chain_f0 + Q->chain_k * S->ncell * (p - S->pitch_ref)) / p;
    for (int k = 0; k < Q->chain_count; k++) {
      int a = Q->chain_first + k;
      band_add(Q, band, a, a, 2.0 * t);
      if (k + 1 < Q->chain_count) band_add(Q, band, a + 1, a, -t);
    }
  }
}

// in-place banded LDL^T (no pivoting); 0 on a zero or non-finite pivot
static int ldl_factor(double* band, double* diag, int n, int bw) {
  int w = bw + 1;
  for (int i = 0; i < n; i++) {
    int lo = i - bw > 0 ? i - bw : 0;
    double* li = band + (size_t)i * w;
    for (int j = lo; j < i; j++) {
      const double* lj = band + (size_t)j * w;
      double s = li[i - j];
      int klo = lo > j - bw ? lo : j - bw;
      for (int k = klo; k < j; k++) s -= li[i - k] * diag[k] * lj[j - k];
      li[i - j] = s / diag[j];
    }
    double s = li[0];
    for (int k = lo; k < i; k++) s -= li[i - k] * li[i - k] * diag[k];
    if (!(fabs(s) > 0.0) || !isfinite(s)) return 0;
    diag[i] = s;
    li[0] = 1.0;
  }
  return 1;
}

// x = B^-1 b in the operator's order (b and x may alias)
static void ldl_solve(const pmSkinQs* Q, const double* band, const double* diag, int n, const double* b, double* x) {
  int w = Q->bw + 1;
  double* t = Q->tmp;
  for (int i = 0; i < n; i++) t[i] = b[Q->perm[i]];
  for (int i = 0; i < n; i++) {
    int lo = i - Q->bw > 0 ? i - Q->bw : 0;
    const double* li = band + (size_t)i * w;
    for (int k = lo; k < i; k++) t[i] -= li[i - k] * t[k];
  }
  for (int i = 0; i < n; i++) t[i] /= diag[i];
  for (int i = n - 1; i >= 0; i--) {
    int hi = i + Q->bw < n - 1 ? i + Q->bw : n - 1;
    for (int k = i + 1; k <= hi; k++) t[i] -= band[(size_t)k * w + (k - i)] * t[k];
  }
  for (int i = 0; i < n; i++) x[Q->perm[i]] = t[i];
}

// g = K_t(p) u (per unit tension), returns Q = u^T g / 2
static double tension_gradient(const pmSkin* S, double p, const double* u, double* g) {
  double ratio = p / S->pitch_ref;
  memset(g, 0, sizeof(double) * S->n);
  for (int e = 0; e < S->nterm; e++) {
    if (!S->tens[e]) continue;
    double s = pow(ratio, S->expo[e]) / S->nref;
    for (int i = 0; i < S->n; i++) {
      double acc = 0.0;
      for (int k = S->rowptr[e][i]; k < S->rowptr[e][i + 1]; k++) acc += S->val[e][k] * u[S->col[e][k]];
      g[i] += s * acc;
    }
  }
  double q = 0.0;
  for (int i = 0; i < S->n; i++) q += 0.5 * u[i] * g[i];
  return q;
}

// MuJoCo's generalised force on the unknowns at the current positions (velocities as they are)
static void residual(const mjModel* m, mjData* d, const pmSkin* S, double* r) {
  mj_kinematics(m, d);
  mj_comPos(m, d);
  mj_tendon(m, d);
  mj_fwdVelocity(m, d);
  for (int i = 0; i < S->n; i++) r[i] = d->qfrc_passive[S->dadr[i]] - d->qfrc_bias[S->dadr[i]];
}

static double tension_at(const pmSkin* S, double p) {
  return S->n0 + S->kn * (p / S->pitch_rest - 1.0);
}

// the bucket's factor (a function of the bucket alone); 0 if it is singular
static int bucket_factor(const mjModel* m, pmSkin* S, double p) {
  pmSkinQs* Q = &S->qs;
  int b = (int)lround(log(p / S->pitch_ref) / Q->log_step);
  if (Q->have_bucket && Q->bucket == b) return 1;
  double pb = S->pitch_ref * exp(b * Q->log_step);
  assemble(m, S, pb, tension_at(S, pb), Q->band);
  Q->have_bucket = ldl_factor(Q->band, Q->diag, S->n, Q->bw);
  Q->bucket = b;
  return Q->have_bucket;
}

// dz = H^-1 r with H = B + c g g^T (Sherman-Morrison; g = K_t u at the current u)
static void newton_update(const pmSkin* S, const double* band, const double* diag, double p, const double* u) {
  pmSkinQs* Q = (pmSkinQs*)&S->qs;
  int n = S->n;
  ldl_solve(Q, band, diag, n, Q->r, Q->dz);
  double c = S->pitch_reaction ? S->stretch_c : 0.0;
  if (c == 0.0) return;
  tension_gradient(S, p, u, Q->g);
  ldl_solve(Q, band, diag, n, Q->g, Q->y);
  double gx = 0.0, gy = 0.0;
  for (int i = 0; i < n; i++) {
    gx += Q->g[i] * Q->dz[i];
    gy += Q->g[i] * Q->y[i];
  }
  double a = c * gx / (1.0 + c * gy);
  for (int i = 0; i < n; i++) Q->dz[i] -= a * Q->y[i];
}

int pm_skin_qs_project(const mjModel* m, mjData* d, pmSkin* S, mjtNum* state, double period_s) {
  pmSkinQs* Q = &S->qs;
  int n = S->n;
  for (int i = 0; i < n; i++) {
    Q->z0[i] = d->qpos[S->qadr[i]];
    Q->v0[i] = d->qvel[S->dadr[i]];
    d->qvel[S->dadr[i]] = 0.0;
  }
  residual(m, d, S, Q->r);
  double p = pm_skin_pitch(m, d, S);
  int ok = bucket_factor(m, S, p);
  int nfactor = 0;   // this projection's own (the bucket's is cached: not a function of the state)
  const double *band = Q->band, *diag = Q->diag;
  double step = INFINITY, prev = INFINITY;
  int it = 0, converged = 0;
  for (it = 1; it <= Q->max_iter; it++) {
    if (it > 1) residual(m, d, S, Q->r);
    int finite = 1;
    for (int i = 0; i < n; i++) finite &= isfinite(Q->r[i]) != 0;
    if (!finite) break;
    for (int i = 0; i < n; i++) S->u[i] = d->qpos[S->qadr[i]] - m->qpos0[S->qadr[i]];
    if (!ok || (it > 1 && (step > QS_CHORD_BELOW || step > QS_CONTRACTION * prev))) {
      // the exact tangent at this iterate, for the rest of this projection
      double q = S->pitch_reaction ? tension_gradient(S, p, S->u, Q->g) : 0.0;
      assemble(m, S, p, tension_at(S, p) + S->stretch_c * q * (S->pitch_reaction ? 1.0 : 0.0), Q->band_x);
      if (!ldl_factor(Q->band_x, Q->diag_x, n, Q->bw)) break;
      nfactor++;
      band = Q->band_x;
      diag = Q->diag_x;
      ok = 1;
      step = INFINITY;
    }
    newton_update(S, band, diag, p, S->u);
    prev = step;
    step = 0.0;
    for (int i = 0; i < n; i++) {
      d->qpos[S->qadr[i]] += Q->dz[i];
      double a = fabs(Q->dz[i]);
      if (!(a <= step)) step = a;   // a NaN update is the largest
    }
    if (!isfinite(step)) break;
    if (step < Q->tol) {
      converged = 1;
      break;
    }
  }
  if (it > Q->max_iter) it = Q->max_iter;
  for (int i = 0; i < n; i++) {
    double dz = d->qpos[S->qadr[i]] - Q->z0[i];
    d->qvel[S->dadr[i]] = period_s > 0.0 ? Q->v0[i] + dz / period_s : Q->v0[i];
  }
  if (state) {
    state[PM_QS_ITER] = it;
    state[PM_QS_UPDATE] = step;
    state[PM_QS_FAILED] = converged ? 0.0 : 1.0;
    state[PM_QS_FACTOR] = nfactor;
  }
  return converged;
}
