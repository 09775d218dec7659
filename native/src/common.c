// The plugins' declared contracts, attribute parsing, tables and numpy-compatible
// interpolation (see common.h).
#include "common.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void pm_config_init(pmConfig* c, const mjModel* m, int instance, const pmContract* contract) {
  c->m = m;
  c->instance = instance;
  c->plugin = contract->plugin;
  c->contract = contract;
  c->err[0] = '\0';
}

void pm_fail(pmConfig* c, const char* fmt, ...) {
  if (c->err[0]) {
    return;
  }
  const char* name = mj_id2name(c->m, mjOBJ_PLUGIN, c->instance);
  int n = snprintf(c->err, PM_ERRLEN, "%s instance '%s': ", c->plugin,
                   name ? name : "(unnamed)");
  if (n < 0 || n >= PM_ERRLEN) {
    return;
  }
  va_list ap;
  va_start(ap, fmt);
  vsnprintf(c->err + n, PM_ERRLEN - n, fmt, ap);
  va_end(ap);
}

static const char* raw(pmConfig* c, const char* name) {
  const char* v = mj_getPluginConfig(c->m, c->instance, name);
  if (!v) {
    return NULL;
  }
  while (isspace((unsigned char)*v)) v++;
  return *v ? v : NULL;
}

static double pm_num(pmConfig* c, const char* name, double def, double lo, double hi,
              int lo_open, int hi_open, const char* unit) {
  const char* v = raw(c, name);
  if (!v) {
    if (isnan(def)) {
      pm_fail(c, "attribute %s is required (%s%g, %g%s %s)", name, lo_open ? "(" : "[", lo, hi,
              hi_open ? ")" : "]", unit);
    }
    return def;
  }
  char* end = NULL;
  errno = 0;
  double x = strtod(v, &end);
  while (end && isspace((unsigned char)*end)) end++;
  if (end == v || (end && *end) || errno == ERANGE || !isfinite(x)) {
    pm_fail(c, "attribute %s='%s' is not a finite number", name, v);
    return def;
  }
  int bad = lo_open ? !(x > lo) : !(x >= lo);
  bad = bad || (hi_open ? !(x < hi) : !(x <= hi));
  if (bad) {
    pm_fail(c, "attribute %s=%.17g is outside the allowed range %s%g, %g%s %s", name, x,
            lo_open ? "(" : "[", lo, hi, hi_open ? ")" : "]", unit);
  }
  return x;
}

static int pm_choice(pmConfig* c, const char* name, int def, const char* const* choices) {
  const char* v = raw(c, name);
  if (!v) {
    return def;
  }
  for (int i = 0; choices[i]; i++) {
    if (!strcmp(v, choices[i])) {
      return i;
    }
  }
  char allowed[256] = "";
  for (int i = 0; choices[i]; i++) {
    strncat(allowed, i ? ", " : "", sizeof(allowed) - strlen(allowed) - 1);
    strncat(allowed, choices[i], sizeof(allowed) - strlen(allowed) - 1);
  }
  pm_fail(c, "attribute %s='%s' is not one of: %s", name, v, allowed);
  return def;
}

static const char* pm_str(pmConfig* c, const char* name, int required) {
  const char* v = raw(c, name);
  if (!v && required) {
    pm_fail(c, "attribute %s is required", name);
  }
  return v;
}

//------------------------------------ declared attributes -----------------------------------------

static const pmAttr* find_attr(pmConfig* c, const char* name) {
  const pmContract* k = c->contract;
  for (int i = 0; i < k->nattr; i++) {
    if (!strcmp(k->attrs[i].name, name)) return k->attrs + i;
  }
  pm_fail(c, "attribute %s is not declared (a fault of the plugin library)", name);
  return NULL;
}

// a range end or default: a number, or the value of another declared attribute
static double resolve(pmConfig* c, const char* text) {
  char* end = NULL;
  double x = strtod(text, &end);
  if (end != text && !*end) return x;
  return pm_number(c, text);
}

double pm_number(pmConfig* c, const char* name) {
  const pmAttr* a = find_attr(c, name);
  if (!a) return NAN;
  double def = !a->def ? NAN : (*a->def ? resolve(c, a->def) : 0.0);
  double lo = resolve(c, a->lo), hi = resolve(c, a->hi);
  return pm_num(c, name, def, lo, hi, a->bounds[0] == '(', a->bounds[1] == ')', a->unit);
}

int pm_pick(pmConfig* c, const char* name) {
  const pmAttr* a = find_attr(c, name);
  if (!a) return 0;
  // split "a|b|c" into a NULL-terminated list
  static const int kMax = 16;
  char buf[256];
  const char* list[17];
  snprintf(buf, sizeof(buf), "%s", a->choices);
  int n = 0, def = 0;
  for (char *save = NULL, *tok = strtok_r(buf, "|", &save); tok && n < kMax;
       tok = strtok_r(NULL, "|", &save)) {
    if (a->def && !strcmp(tok, a->def)) def = n;
    list[n++] = tok;
  }
  list[n] = NULL;
  if (!a->def && !raw(c, name)) {
    pm_fail(c, "attribute %s is required (one of %s)", name, a->choices);
    return 0;
  }
  return pm_choice(c, name, def, list);
}

const char* pm_text(pmConfig* c, const char* name) {
  const pmAttr* a = find_attr(c, name);
  if (!a) return NULL;
  return pm_str(c, name, a->def == NULL);
}

FILE* pm_table_open(pmConfig* c, const char* name, const char* value) {
  int id = mj_name2id(c->m, mjOBJ_TEXT, value);
  FILE* f = NULL;
  if (id >= 0) {
    // text_size counts the terminating NUL
    int size = c->m->text_size[id] - 1;
    f = fmemopen(c->m->text_data + c->m->text_adr[id], size > 0 ? size : 0, "r");
    if (!f) pm_fail(c, "attribute %s: cannot read the model's text '%s'", name, value);
    return f;
  }
  f = fopen(value, "r");
  if (!f) {
    pm_fail(c, "attribute %s: '%s' is neither a <custom><text> element of the model nor a readable "
            "file (%s)", name, value, strerror(errno));
  }
  return f;
}

int pm_table_csv(pmConfig* c, const char* name, const char* value, pmCsv* out) {
  FILE* f = pm_table_open(c, name, value);
  if (!f) {
    memset(out, 0, sizeof(*out));
    return 0;
  }
  char err[PM_ERRLEN];
  if (!pm_csv_read_file(f, value, out, err, sizeof(err))) {
    pm_fail(c, "attribute %s: %s", name, err);
    return 0;
  }
  return 1;
}

//------------------------------------ the exported contract ---------------------------------------

#define PM_MAXPLUGIN 8
static const pmContract* g_contracts[PM_MAXPLUGIN];
static int g_ncontract = 0;
static char* g_json[PM_MAXPLUGIN];

const char* const* pm_contract_add(const pmContract* k) {
  const char** names = (const char**)malloc(sizeof(char*) * (k->nattr ? k->nattr : 1));
  for (int i = 0; i < k->nattr; i++) names[i] = k->attrs[i].name;
  int known = 0;
  for (int i = 0; i < g_ncontract; i++) known = known || g_contracts[i] == k;
  if (!known && g_ncontract < PM_MAXPLUGIN) g_contracts[g_ncontract++] = k;
  return names;
}

typedef struct {
  char* s;
  size_t n, cap;
} pmBuf;

static void put(pmBuf* b, const char* text) {
  size_t len = strlen(text);
  if (b->n + len + 1 > b->cap) {
    b->cap = 2 * (b->n + len + 1);
    b->s = (char*)realloc(b->s, b->cap);
  }
  memcpy(b->s + b->n, text, len + 1);
  b->n += len;
}

// a JSON string (or null)
static void put_str(pmBuf* b, const char* key, const char* v, int comma) {
  put(b, "\"");
  put(b, key);
  put(b, "\": ");
  if (!v) {
    put(b, "null");
  } else {
    put(b, "\"");
    for (const char* p = v; *p; p++) {
      char ch[3] = {*p, 0, 0};
      if (*p == '"' || *p == '\\') { ch[0] = '\\'; ch[1] = *p; }
      put(b, ch);
    }
    put(b, "\"");
  }
  if (comma) put(b, ", ");
}

static char* contract_json(const pmContract* k) {
  pmBuf b = {NULL, 0, 0};
  put(&b, "{");
  put_str(&b, "plugin", k->plugin, 1);
  put_str(&b, "summary", k->summary, 1);
  put(&b, "\"attributes\": [");
  for (int i = 0; i < k->nattr; i++) {
    const pmAttr* a = k->attrs + i;
    put(&b, i ? ", {" : "{");
    put_str(&b, "name", a->name, 1);
    put_str(&b, "kind", a->kind, 1);
    put_str(&b, "default", a->def, 1);
    put_str(&b, "lo", a->lo, 1);
    put_str(&b, "hi", a->hi, 1);
    put_str(&b, "bounds", a->bounds, 1);
    put_str(&b, "choices", a->choices, 1);
    put_str(&b, "unit", a->unit, 1);
    put_str(&b, "doc", a->doc, 0);
    put(&b, "}");
  }
  put(&b, "], \"state\": [");
  for (int i = 0; i < k->nstate; i++) {
    const pmStateRow* r = k->state + i;
    put(&b, i ? ", {" : "{");
    put_str(&b, "where", r->where, 1);
    put_str(&b, "size", r->size, 1);
    put_str(&b, "when", r->when, 1);
    put_str(&b, "what", r->what, 1);
    put_str(&b, "reset", r->reset, 0);
    put(&b, "}");
  }
  put(&b, "]}");
  return b.s;
}

// the contract of `plugin` as JSON (NULL if unknown); names of all plugins with plugin NULL
__attribute__((visibility("default"))) const char* pammorph_mj_plugin_contract(const char* plugin) {
  static char names[256];
  if (!plugin) {
    names[0] = '\0';
    for (int i = 0; i < g_ncontract; i++) {
      strncat(names, i ? " " : "", sizeof(names) - strlen(names) - 1);
      strncat(names, g_contracts[i]->plugin, sizeof(names) - strlen(names) - 1);
    }
    return names;
  }
  for (int i = 0; i < g_ncontract; i++) {
    if (!strcmp(g_contracts[i]->plugin, plugin)) {
      if (!g_json[i]) g_json[i] = contract_json(g_contracts[i]);
      return g_json[i];
    }
  }
  return NULL;
}

//------------------------------------ CSV ---------------------------------------------------------

void pm_csv_free(pmCsv* t) {
  if (t->header) {
    for (int i = 0; i < t->ncol; i++) free(t->header[i]);
  }
  free(t->header);
  free(t->data);
  t->header = NULL;
  t->data = NULL;
  t->nrow = t->ncol = 0;
}

static char* trim(char* s) {
  while (isspace((unsigned char)*s)) s++;
  char* e = s + strlen(s);
  while (e > s && isspace((unsigned char)e[-1])) *--e = '\0';
  return s;
}

int pm_csv_read(const char* path, pmCsv* out, char* err, size_t errlen) {
  memset(out, 0, sizeof(*out));
  FILE* f = fopen(path, "r");
  if (!f) {
    snprintf(err, errlen, "cannot open '%s' (%s)", path, strerror(errno));
    return 0;
  }
  return pm_csv_read_file(f, path, out, err, errlen);
}

int pm_csv_read_file(FILE* f, const char* path, pmCsv* out, char* err, size_t errlen) {
  memset(out, 0, sizeof(*out));
  size_t cap = 0;
  char* line = NULL;
  ssize_t len;
  int lineno = 0, cap_rows = 0;
  int ok = 1;
  while ((len = getline(&line, &cap, f)) != -1) {
    lineno++;
    char* s = trim(line);
    if (!*s || *s == '#') {
      continue;
    }
    if (!out->header) {
      int n = 1;
      for (char* p = s; *p; p++) n += (*p == ',');
      out->ncol = n;
      out->header = (char**)calloc(n, sizeof(char*));
      char* save = NULL;
      int i = 0;
      for (char* tok = strtok_r(s, ",", &save); tok && i < n; tok = strtok_r(NULL, ",", &save)) {
        out->header[i++] = strdup(trim(tok));
      }
      if (i != n) {
        snprintf(err, errlen, "%s:%d: empty header cell", path, lineno);
        ok = 0;
        break;
      }
      continue;
    }
    if (out->nrow == cap_rows) {
      cap_rows = cap_rows ? 2 * cap_rows : 64;
      out->data = (double*)realloc(out->data, sizeof(double) * cap_rows * out->ncol);
    }
    double* row = out->data + (size_t)out->nrow * out->ncol;
    char* p = s;
    for (int j = 0; j < out->ncol; j++) {
      char* end = NULL;
      errno = 0;
      row[j] = strtod(p, &end);
      if (end == p || errno == ERANGE || !isfinite(row[j])) {
        snprintf(err, errlen, "%s:%d: cell %d is not a finite number", path, lineno, j + 1);
        ok = 0;
        break;
      }
      while (isspace((unsigned char)*end)) end++;
      if (j < out->ncol - 1) {
        if (*end != ',') {
          snprintf(err, errlen, "%s:%d: expected %d cells", path, lineno, out->ncol);
          ok = 0;
          break;
        }
        p = end + 1;
      } else if (*end) {
        snprintf(err, errlen, "%s:%d: expected %d cells", path, lineno, out->ncol);
        ok = 0;
      }
    }
    if (!ok) break;
    out->nrow++;
  }
  free(line);
  fclose(f);
  if (ok && !out->header) {
    snprintf(err, errlen, "%s: no header row", path);
    ok = 0;
  }
  if (!ok) {
    pm_csv_free(out);
  }
  return ok;
}

//------------------------------------ numpy.interp ------------------------------------------------

double pm_interp(double x, const double* xp, const double* fp, int n) {
  if (isnan(x)) {
    return x;
  }
  if (x < xp[0]) {
    return fp[0];
  }
  if (x > xp[n - 1]) {
    return fp[n - 1];
  }
  // j with xp[j] <= x < xp[j+1] (j = n-1 at the right end)
  int lo = 0, hi = n - 1;
  if (x >= xp[n - 1]) {
    return fp[n - 1];
  }
  while (hi - lo > 1) {
    int mid = (lo + hi) / 2;
    if (x >= xp[mid]) lo = mid; else hi = mid;
  }
  int j = lo;
  if (xp[j] == x) {
    return fp[j];
  }
  double slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]);
  double r = slope * (x - xp[j]) + fp[j];
  if (isnan(r)) {
    r = slope * (x - xp[j + 1]) + fp[j + 1];
    if (isnan(r) && fp[j] == fp[j + 1]) r = fp[j];
  }
  return r;
}
