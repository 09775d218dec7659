// Shared helpers of the pammorph_mj MuJoCo plugins: the declared attribute contract of each
// plugin and its parsing with range checks, tables (embedded in the model or CSV files) and the
// linear interpolation of numpy.interp.
//
// Every routine that reproduces a Python reference (pammorph_mj/physics/pneumatics/, pam.py)
// evaluates the same expression in the same order; the library is compiled with
// -ffp-contract=off so that no multiply-add is fused (see CMakeLists.txt).
#ifndef PAMMORPH_NATIVE_COMMON_H_
#define PAMMORPH_NATIVE_COMMON_H_

#include <stddef.h>
#include <stdio.h>

#include <mujoco/mujoco.h>

#define PM_ERRLEN 512

//------------------------------------ the contract ------------------------------------------------
// One row per <config> attribute of a plugin. The table is the only declaration: the names
// registered with MuJoCo, the parsing (default, range, choices), the Python side
// (pammorph_mj.core.plugins.contract) and native/README.md's tables all come from it.
// Every field is text, so that a row prints as it is written:
//   kind     "number", "choice", "table" (a <custom><text> name or a CSV path), "text"
//   def      NULL: required; "": none (the feature is off when absent); otherwise the value, or
//            the name of another attribute whose value is the default
//   lo, hi   range ends (numbers, or another attribute's name); bounds "[]", "(]", "[)", "()"
//   choices  "a|b|c" for a choice
typedef struct {
  const char* name;
  const char* kind;
  const char* def;
  const char* lo;
  const char* hi;
  const char* bounds;
  const char* choices;
  const char* unit;
  const char* doc;
} pmAttr;

#define PM_NUMBER(name, def, lo, hi, bounds, unit, doc) {name, "number", def, lo, hi, bounds, NULL, unit, doc}
#define PM_CHOICE(name, def, choices, doc) {name, "choice", def, NULL, NULL, NULL, choices, "", doc}
#define PM_TABLE(name, def, doc) {name, "table", def, NULL, NULL, NULL, NULL, "", doc}
#define PM_TEXT(name, def, doc) {name, "text", def, NULL, NULL, NULL, NULL, "", doc}

// One row per block of a plugin's MuJoCo state (act of an actuator, or plugin_state).
typedef struct {
  const char* where;  // "act" or "plugin_state"
  const char* size;   // "1", "2", "k", ...
  const char* when;   // condition under which the block is present ("" always)
  const char* what;   // the quantity, with its unit
  const char* reset;  // its meaning at reset (state 0)
} pmStateRow;

typedef struct {
  const char* plugin;
  const char* summary;
  const pmAttr* attrs;
  int nattr;
  const pmStateRow* state;
  int nstate;
} pmContract;

// registers the contract (for pammorph_mj_plugin_contract) and returns the attribute names
// in table order, for mjpPlugin.attributes (kept for the life of the process)
const char* const* pm_contract_add(const pmContract* k);

// parser of one plugin instance's <config> attributes; the first error is kept in err
typedef struct {
  const mjModel* m;
  int instance;
  const char* plugin;   // "pammorph.pam"
  const pmContract* contract;
  char err[PM_ERRLEN];  // empty while no error
} pmConfig;

void pm_config_init(pmConfig* c, const mjModel* m, int instance, const pmContract* contract);

// the declared attribute `name`, parsed: a number within its range (default from the table),
// the index of a choice, or the text of a table/text attribute (NULL when absent and not
// required). An undeclared name is a programming error, reported as an instance error.
double pm_number(pmConfig* c, const char* name);
int pm_pick(pmConfig* c, const char* name);
const char* pm_text(pmConfig* c, const char* name);

// the table named by attribute `name`: the model's <custom><text> element of that name if
// there is one, else a CSV file at that path; NULL (an error kept in c) if it cannot be opened
FILE* pm_table_open(pmConfig* c, const char* name, const char* value);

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
// reads an open stream (closed here); `what` names it in messages
int pm_csv_read_file(FILE* f, const char* what, pmCsv* out, char* err, size_t errlen);
// the table of attribute `name` (pm_table_open + pm_csv_read_file); errors kept in c
int pm_table_csv(pmConfig* c, const char* name, const char* value, pmCsv* out);
void pm_csv_free(pmCsv* t);

// numpy.interp(x, xp, fp) for increasing xp (n >= 2), same operations as numpy's C loop
double pm_interp(double x, const double* xp, const double* fp, int n);

#endif  // PAMMORPH_NATIVE_COMMON_H_
