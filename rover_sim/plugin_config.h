// Reading a MuJoCo plugin's configuration: the helpers shared by the rover_sim plugins,
// rover_sim/soil/soil.c and rover_sim/firmware/firmware.c (each includes "../plugin_config.h").
// A value is a whole word (a number) or a list of words; a number is accepted in a range whose
// text the plugins' warnings give in the words of checks.number ("> 0", "in [0, 1)").
// The includer defines _POSIX_C_SOURCE 200809L before any header (strtok_r under -std=c11).
#ifndef ROVER_SIM_PLUGIN_CONFIG_H_
#define ROVER_SIM_PLUGIN_CONFIG_H_

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

// a whole word (blanks around it allowed) as a finite decimal number, else -1: no hex, no
// "nan" or "inf", no trailing characters
static inline int parse_number(const char* s, double* v) {
  if (!s) return -1;
  size_t n = strlen(s);
  if (n == 0 || strspn(s, " \t\n+-.0123456789eE") != n) return -1;
  char* end = NULL;
  *v = strtod(s, &end);
  if (end == s) return -1;
  end += strspn(end, " \t\n");
  return *end == 0 && isfinite(*v) ? 0 : -1;
}

// v in [low, high], either end open (high INFINITY: no upper bound)
static inline int in_bounds(double v, double low, double high, int low_open, int high_open) {
  return (low_open ? v > low : v >= low) && (high_open ? v < high : v <= high);
}

// the range's text: ">= 0", "> 0" without an upper bound, else "in [0, 1)"
static inline void bounds_text(char* out, size_t size, double low, double high, int low_open,
                               int high_open) {
  if (isinf(high)) {
    snprintf(out, size, "%s %g", low_open ? ">" : ">=", low);
  } else {
    snprintf(out, size, "in %c%g, %g%c", low_open ? '(' : '[', low, high, high_open ? ')' : ']');
  }
}

// the space-separated words of the config value 'key' into out[max] (pointers into buf): their
// count (0 without the key), or -1 if there are more than max or the value does not fit in buf
static inline int cfg_words(const mjModel* m, int instance, const char* key, char* buf, int size,
                            char** out, int max) {
  const char* s = mj_getPluginConfig(m, instance, key);
  if (!s || strlen(s) >= (size_t)size) return s ? -1 : 0;
  strcpy(buf, s);
  int n = 0;
  char* rest = NULL;  // strtok_r: no hidden state shared between threads making mjData
  for (char* tok = strtok_r(buf, " \t\n", &rest); tok; tok = strtok_r(NULL, " \t\n", &rest)) {
    if (n == max) return -1;
    out[n++] = tok;
  }
  return n;
}

#endif  // ROVER_SIM_PLUGIN_CONFIG_H_
