// The pammorph.skin instance (skin.c) and its quasi-static projection (skin_qs.c).
#ifndef PAMMORPH_NATIVE_SKIN_H_
#define PAMMORPH_NATIVE_SKIN_H_

#include <mujoco/mujoco.h>

#define PM_MAXTERM 16

// diagnostic slots after the pressures in plugin_state (quasi-static projection only)
#define PM_QS_NSTATE 4
#define PM_QS_ITER 0     // Newton iterations of the last projection
#define PM_QS_UPDATE 1   // its last update, max |dz| (m, rad)
#define PM_QS_FAILED 2   // 1 if it did not converge (the state keeps its last iterate)
#define PM_QS_FACTOR 3   // exact-tangent factorizations it made (0: the pitch bucket's tangent sufficed)

// the quasi-static projection: the operator's unknowns at their static equilibrium after each step
typedef struct {
  int on;
  double tol;             // largest update at convergence (m, rad)
  int max_iter;
  double log_step;        // log(1 + tangent_pitch_step): the tangent's pitch bucket
  double chain_f0, chain_k;  // rib chain tension F = f0 + k n_cells (p - p_ref) (N, N/m)
  int chain_first, chain_count;  // its unknowns: the interior ribs' z, consecutive
  // banded LDL^T of the permuted tangent (reverse Cuthill-McKee order)
  int bw;
  int* perm;    // [n] new -> old
  int* iperm;   // [n] old -> new
  double *band, *diag;    // bucket factor: [n (bw+1)], [n]
  double *band_x, *diag_x;  // a projection's own refactored tangent
  int bucket, have_bucket;
  double *r, *dz, *g, *y, *z0, *v0, *tmp;   // [n] scratch
} pmSkinQs;

typedef struct {
  // operator: CSR per term on the n unknowns
  int n, nterm;
  int* qadr;   // [n] qpos address
  int* dadr;   // [n] dof address
  int* jnt;    // [n] joint id
  int *rowptr[PM_MAXTERM], *col[PM_MAXTERM];
  double* val[PM_MAXTERM];
  double expo[PM_MAXTERM];
  int tens[PM_MAXTERM];
  double pitch_ref, pitch_rest, n0, kn, nref;
  int ncell, body_first, body_last;
  int pitch_reaction;  // FMC tension from its arc length + -dE/dp on the pitch bodies
  double stretch_c;    // k_n / (width n_cells pitch_rest): tension per unit membrane energy Q
  double* ft;          // [n] scratch: sum of the tension terms' (g / N_ref) K_e u
  double* u;   // [n] scratch
  double* f;   // [n] scratch
  // pressure
  int flex, ntri;
  double p_default;
  double* cfrc;  // [nbody x 6] scratch
  double* vx;    // [nvert x 3] scratch: the flex's vertex positions from its bodies' poses
  int nbody;
  pmSkinQs qs;
} pmSkin;

// the current rib pitch (m) from the pitch bodies' positions
double pm_skin_pitch(const mjModel* m, const mjData* d, const pmSkin* S);

// quasi-static projection (skin_qs.c)
int pm_skin_qs_setup(pmSkin* S, const mjModel* m, char* err, int errlen);
void pm_skin_qs_free(pmSkin* S);
// moves the unknowns to equilibrium; velocities: v + dz / period_s (period_s > 0) or unchanged
// (period_s == 0: a state at rest). Writes the diagnostics into state. Returns 1 if converged.
int pm_skin_qs_project(const mjModel* m, mjData* d, pmSkin* S, mjtNum* state, double period_s);

#endif  // PAMMORPH_NATIVE_SKIN_H_
