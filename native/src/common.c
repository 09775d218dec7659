// Attribute parsing, CSV reading and numpy-compatible interpolation (see common.h).
#include "common.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void pm_config_init(pmConfig* c, const mjModel* m, int instance, const char* plugin) {
  c->m = m;
  c->instance = instance;
  c->plugin = plugin;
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

double pm_num(pmConfig* c, const char* name, double def, double lo, double hi,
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

int pm_choice(pmConfig* c, const char* name, int def, const char* const* choices) {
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

const char* pm_str(pmConfig* c, const char* name, int required) {
  const char* v = raw(c, name);
  if (!v && required) {
    pm_fail(c, "attribute %s is required (a CSV file path)", name);
  }
  return v;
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
