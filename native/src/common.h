// Shared helpers of the pammorph_mj MuJoCo plugins: attribute parsing with range checks,
// CSV tables and the linear interpolation of numpy.interp.
//
// Every routine that reproduces a Python reference (pammorph_mj.pneumatics.scalar, pam.py)
// evaluates the same expression in the same order; the library is compiled with
// -ffp-contract=off so that no multiply-add is fused (see CMakeLists.txt).
#ifndef PAMMORPH_NATIVE_COMMON_H_
#define PAMMORPH_NATIVE_COMMON_H_

#include <stddef.h>

#include <mujoco/mujoco.h>

#define PM_ERRLEN 512

// parser of one plugin instance's <config> attributes; the first error is kept in err
typedef struct {
  const mjModel* m;
  int instance;
  const char* plugin;   // "pammorph.pam"
  char err[PM_ERRLEN];  // empty while no error
} pmConfig;

void pm_config_init(pmConfig* c, const mjModel* m, int instance, const char* plugin);

// number attribute: missing -> def (required: def is NAN, a missing value is an error);
// outside [lo, hi] (open ends where *_open) -> error naming the attribute and the range
double pm_num(pmConfig* c, const char* name, double def, double lo, double hi,
              int lo_open, int hi_open, const char* unit);

// choice attribute: returns the index in choices (NULL-terminated), def if missing
int pm_choice(pmConfig* c, const char* name, int def, const char* const* choices);

// string attribute (NULL if missing and not required)
const char* pm_str(pmConfig* c, const char* name, int required);

// error for this instance (printf-like), kept only if no earlier error
void pm_fail(pmConfig* c, const char* fmt, ...);

// a CSV file of numbers with one header row of names; lines starting with '#' are skipped
typedef struct {
  int nrow, ncol;
  char** header;   // ncol names
  double* data;    // nrow x ncol, row major
} pmCsv;

// reads path; on failure returns 0 and writes a message to err
int pm_csv_read(const char* path, pmCsv* out, char* err, size_t errlen);
void pm_csv_free(pmCsv* t);

// numpy.interp(x, xp, fp) for increasing xp (n >= 2), same operations as numpy's C loop
double pm_interp(double x, const double* xp, const double* fp, int n);

#endif  // PAMMORPH_NATIVE_COMMON_H_
