// rover_sim.firmware -- a MuJoCo engine plugin: the rover's wheel firmware inside mj_step.
//
// One instance drives the motors named in 'wheels' (actuators on the wheel hinges; their ctrl
// is the motor duty in [-1, 1]). Every 'servo_steps' physics steps it runs one cycle of its
// servo law (laws.c, p2os.c: the arithmetic of controllers/pid.py, ccc.py, side_ccc.py,
// p2os.py) on
//   - the commanded wheel rates, rad/s: plugin_state's 'command' slots, written by the host
//     (rover_sim.firmware.attach.Firmware.command; the firmware keeps the last command, as the
//     robot's controller board keeps its last velocity command);
//   - the encoder angles: each wheel's jointpos sensor quantized at the servo rate,
//     floor(angle CPR / 2 pi + phase) 2 pi / CPR (rover_sim/sensors.py, Encoders.angle_list);
// and holds the duty it computes for the cycle, writing it into the motors' ctrl in every
// forward pass (the passive stage, before MuJoCo's actuation reads ctrl).
//
// Timing, as rover_sim.runner's Python loop runs the numpy controllers: the angles of a cycle
// are the sensor readings of the last physics step before it (what sensordata holds after
// mj_step), sampled in the plugin's advance; the law runs in the first forward pass of the
// cycle, on the command of that moment. The first forward pass after a reset starts the
// firmware on the readings of that pass (rover_sim.episode's settle starts the same way).
//
// The record: the host may lend the plugin an array (rover_firmware_record, through
// rover_sim.firmware.attach.Firmware.recording) into which it copies the whole sensordata at
// the end of each control period (control_steps physics steps), the copy the Python loop would
// have taken after each period, so that the host steps many periods in one mj_step call.
//
// Every attribute is checked at creation and refused naming it (one warning, init fails).

#define _POSIX_C_SOURCE 200809L  /* strtok_r under -std=c11 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mjplugin.h>
#include <mujoco/mujoco.h>

#include "../plugin_config.h"
#include "firmware.h"

static const char* LAW_NAMES[NLAW] = {"pid", "ccc", "p2os"};

typedef struct {  // a numeric attribute: [low, high], either end open; its law (-1: all)
  const char* name;
  double low, high;
  int low_open, high_open, law;
} Attribute;

#define INF INFINITY
static const Attribute NUMBERS[] = {
    {"counts_per_rev", 1, 2147483648.0, 0, 0, -1}, {"servo_steps", 1, 1e6, 0, 0, -1},
    {"control_steps", 1, 1e6, 0, 0, -1},           {"dt", 0, 1, 1, 0, -1},
    {"no_load_speed", 0, INF, 1, 0, LAW_PID},      {"kp", 0, INF, 0, 0, LAW_PID},
    {"ki", 0, INF, 0, 0, LAW_PID},                 {"kd", 0, INF, 0, 0, LAW_PID},
    {"omega_min", 0, INF, 1, 0, LAW_CCC},          {"pair_kp", 0, INF, 0, 0, LAW_CCC},
    {"pair_ki", 0, INF, 0, 0, LAW_CCC},            {"pair_kd", 0, INF, 0, 0, LAW_CCC},
    {"side_kp", 0, INF, 0, 0, LAW_CCC},            {"side_ki", 0, INF, 0, 0, LAW_CCC},
    {"side_kd", 0, INF, 0, 0, LAW_CCC},            {"wheel_radius", 0, INF, 1, 0, LAW_P2OS},
    {"trans_kp", 10, 50, 0, 0, LAW_P2OS},          {"trans_kv", 10, 800, 0, 0, LAW_P2OS},
    {"trans_ki", 0, 10, 0, 0, LAW_P2OS},           {"trans_acc_mm_s2", 50, 2000, 0, 0, LAW_P2OS},
    {"trans_decel_mm_s2", 50, 2000, 0, 0, LAW_P2OS},
    {"stall_val_pwm", 0, 500, 0, 0, LAW_P2OS},     {"stall_count_ms", 0, 5000, 0, 0, LAW_P2OS},
};
#define NNUMBER ((int)(sizeof(NUMBERS) / sizeof(NUMBERS[0])))
enum { N_CPR = 0, N_SERVO, N_CONTROL, N_DT, N_FIRST_LAW };

static const char* ATTRIBUTES[NNUMBER + 3] = {"law", "wheels", "phases"};

//---------------------------------- configuration ------------------------------------------------

// the attribute's number in its range (counts: whole numbers), else -1 (a warning unless quiet)
static int read_number(const mjModel* m, int instance, const Attribute* a, double* v, int quiet) {
  const char* s = mj_getPluginConfig(m, instance, a->name);
  int whole = a < NUMBERS + N_DT;
  if (!parse_number(s, v) && in_bounds(*v, a->low, a->high, a->low_open, a->high_open) &&
      (!whole || *v == floor(*v))) {
    return 0;
  }
  if (!quiet) {
    char bounds[64];
    bounds_text(bounds, sizeof(bounds), a->low, a->high, a->low_open, a->high_open);
    mju_warning("rover_sim.firmware: '%s' must be a finite %s %s, got '%.64s'", a->name,
                whole ? "whole number" : "number", bounds, s ? s : "");
  }
  return -1;
}

static int read_law(const mjModel* m, int instance, Firmware* f, int quiet) {
  const char* s = mj_getPluginConfig(m, instance, "law");
  for (int k = 0; s && k < NLAW; k++) {
    if (!strcmp(s, LAW_NAMES[k])) {
      f->law = (Law)k;
      return 0;
    }
  }
  if (!quiet) {
    mju_warning("rover_sim.firmware: 'law' must be one of pid, ccc, p2os, got '%.64s'",
                s ? s : "");
  }
  return -1;
}

// the law's numbers (the common ones, then its own); another law's attribute is refused
static int read_numbers(const mjModel* m, int instance, Firmware* f, double* v, int quiet) {
  for (int i = 0; i < NNUMBER; i++) {
    const Attribute* a = &NUMBERS[i];
    int own = a->law < 0 || a->law == (int)f->law || (a->law == LAW_PID && f->law == LAW_CCC);
    if (own && read_number(m, instance, a, &v[i], quiet)) return -1;
    const char* s = mj_getPluginConfig(m, instance, a->name);
    if (!own && s && s[0]) {
      if (!quiet) {
        mju_warning("rover_sim.firmware: '%s' is not a parameter of law '%s'", a->name,
                    LAW_NAMES[f->law]);
      }
      return -1;
    }
  }
  return 0;
}

static int sizes_of(Firmware* f, const double* v, int quiet) {
  f->servo_steps = (int)v[N_SERVO];
  f->control_steps = (int)v[N_CONTROL];
  f->dt = v[N_DT];
  f->window = 1;
  if (f->control_steps % f->servo_steps) {
    if (!quiet) {
      mju_warning("rover_sim.firmware: 'control_steps' (%d) must be a whole number of "
                  "'servo_steps' (%d)", f->control_steps, f->servo_steps);
    }
    return -1;
  }
  if (f->law == LAW_P2OS) {  // p2os.py: window = max(1, round(STALL_WINDOW_S / dt))
    double w = nearbyint(0.5 / f->dt);
    if (w > FW_MAX_WINDOW) {
      if (!quiet) mju_warning("rover_sim.firmware: p2os needs 'dt' >= 0.0005 s");
      return -1;
    }
    f->window = w < 1 ? 1 : (int)w;
  }
  return 0;
}

// law, wheel count, numbers, sizes and layout: what nstate needs (quiet: no warnings)
static int read_config(const mjModel* m, int instance, Firmware* f, double* v, int quiet) {
  char buf[1024], *w[FW_MAX_WHEELS];
  memset(f, 0, sizeof(*f));
  if (read_law(m, instance, f, quiet)) return -1;
  f->n = cfg_words(m, instance, "wheels", buf, sizeof(buf), w, FW_MAX_WHEELS);
  int even = f->n >= 4 && f->n % 2 == 0;
  if (!even || (f->law == LAW_CCC && f->n < 4)) {
    if (!quiet) {
      mju_warning("rover_sim.firmware: 'wheels' must name an even number of 4-%d motors, left "
                  "ones first", FW_MAX_WHEELS);
    }
    return -1;
  }
  if (read_numbers(m, instance, f, v, quiet) || sizes_of(f, v, quiet)) return -1;
  fw_layout(f);
  return 0;
}

// each wheel's motor (an actuator on a hinge) and the jointpos sensor of that hinge
static int read_wheels(const mjModel* m, int instance, Firmware* f) {
  char buf[1024], *w[FW_MAX_WHEELS];
  cfg_words(m, instance, "wheels", buf, sizeof(buf), w, FW_MAX_WHEELS);
  for (int i = 0; i < f->n; i++) {
    int a = mj_name2id(m, mjOBJ_ACTUATOR, w[i]), joint = -1, sensor = -1;
    if (a >= 0 && m->actuator_trntype[a] == mjTRN_JOINT) joint = m->actuator_trnid[2 * a];
    for (int k = 0; joint >= 0 && k < m->nsensor && sensor < 0; k++) {
      if (m->sensor_type[k] == mjSENS_JOINTPOS && m->sensor_objid[k] == joint) sensor = k;
    }
    if (joint < 0 || m->jnt_type[joint] != mjJNT_HINGE || sensor < 0) {
      mju_warning("rover_sim.firmware: 'wheels': motor '%.64s' must be an actuator on a hinge "
                  "with a jointpos sensor", w[i]);
      return -1;
    }
    f->motor[i] = m->actuator_ctrladr[a];
    f->angle_adr[i] = m->sensor_adr[sensor];
  }
  return 0;
}

// 'phases': one encoder phase per wheel, in [0, 1) counts
static int read_phases(const mjModel* m, int instance, Firmware* f) {
  char buf[1024], *w[FW_MAX_WHEELS];
  int n = cfg_words(m, instance, "phases", buf, sizeof(buf), w, FW_MAX_WHEELS);
  int ok = n == f->n;
  for (int i = 0; ok && i < n; i++) {
    ok = !parse_number(w[i], &f->phase[i]) && f->phase[i] >= 0 && f->phase[i] < 1;
  }
  if (!ok) {
    mju_warning("rover_sim.firmware: 'phases' must be %d numbers in [0, 1) (one per wheel), "
                "got '%.64s'", f->n, n ? mj_getPluginConfig(m, instance, "phases") : "");
    return -1;
  }
  return 0;
}

// the law's parameters from the checked numbers
static void set_parameters(Firmware* f, const double* v) {
  const double* p = v + N_FIRST_LAW;
  f->cpr = v[N_CPR];
  f->no_load_speed = p[0];
  f->wheel = (Gains){p[1], p[2], p[3]};
  f->omega_min = p[4];
  f->pair = (Gains){p[5], p[6], p[7]};
  f->side = (Gains){p[8], p[9], p[10]};
  f->wheel_radius = p[11];
  f->p2os = (P2OSParams){p[12], p[13], p[14], p[15], p[16], p[17], p[18]};
  // p2os.py: relax_cycles = int(round(stall_count_ms 1e-3 / dt))
  f->relax_cycles = (int)nearbyint(f->p2os.stall_count_ms * 1e-3 / f->dt);
}

void fw_layout(Firmware* f) {
  Layout* at = &f->at;
  int n = f->n, next = FW_HEAD;
  int ncoupling = f->law == LAW_CCC ? (n == 4 ? 3 : n + 1) : 0;
  int p2os = f->law == LAW_P2OS;
  at->command = next, next += n;
  at->duty = next, next += n;
  at->sample = next, next += n;
  at->ref = next, next += n;
  at->integral = next, next += n;
  at->prev = next, next += p2os ? 0 : n;
  at->eps = next, next += ncoupling;
  at->eps_integral = next, next += ncoupling;
  at->count = next, next += p2os ? n : 0;
  at->profile = next, next += p2os ? n : 0;
  at->error = next, next += p2os ? n : 0;
  at->slow_run = next, next += p2os ? n : 0;
  at->relax = next, next += p2os ? n : 0;
  at->stalls = next, next += p2os ? n : 0;
  at->window = next, next += p2os ? n * f->window : 0;
  at->total = next;
}

//---------------------------------- callbacks -----------------------------------------------------

static int fw_nstate(const mjModel* m, int instance) {
  Firmware f;
  double v[NNUMBER] = {0};
  return read_config(m, instance, &f, v, 1) ? 0 : f.at.total;
}

static int fw_init(const mjModel* m, mjData* d, int instance) {
  Firmware* f = (Firmware*)malloc(sizeof(Firmware));
  double v[NNUMBER] = {0};
  if (!f || read_config(m, instance, f, v, 0) || read_wheels(m, instance, f) ||
      read_phases(m, instance, f)) {
    free(f);
    return -1;
  }
  set_parameters(f, v);
  d->plugin_data[instance] = (uintptr_t)f;
  return 0;
}

static void fw_destroy(mjData* d, int instance) {
  free((Firmware*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}

static void fw_reset(const mjModel* m, mjtNum* state, void* data, int instance) {
  (void)data;
  mju_zero(state, m->plugin_statenum[instance]);
}

// the encoders now: sensors.py Encoders.angle_list, floor(a CPR / 2 pi + phase) 2 pi / CPR
static void sample_encoders(const Firmware* f, const mjData* d, double* s) {
  double rad = FW_TWO_PI / f->cpr;
  for (int i = 0; i < f->n; i++) {
    double a = d->sensordata[f->angle_adr[i]];
    s[f->at.sample + i] = floor(a * f->cpr / FW_TWO_PI + f->phase[i]) * rad;
  }
}

static void fw_compute(const mjModel* m, mjData* d, int instance, int capability) {
  (void)capability;
  const Firmware* f = (const Firmware*)d->plugin_data[instance];
  double* s = d->plugin_state + m->plugin_stateadr[instance];
  if (!s[ST_STARTED]) {  // the first forward pass: the readings of this pass
    sample_encoders(f, d, s);
    fw_cycle(f, s);
  } else if (s[ST_DUE]) {
    fw_cycle(f, s);
    s[ST_DUE] = 0.0;
  }
  for (int i = 0; i < f->n; i++) d->ctrl[f->motor[i]] = s[f->at.duty + i];
}

// after each physics step: the encoders at a cycle's end, the record at a period's end
static void fw_advance(const mjModel* m, mjData* d, int instance) {
  const Firmware* f = (const Firmware*)d->plugin_data[instance];
  double* s = d->plugin_state + m->plugin_stateadr[instance];
  s[ST_STEP] += 1.0;
  double step = s[ST_STEP];
  if (fw_mod(step, f->servo_steps) == 0) {
    sample_encoders(f, d, s);
    s[ST_DUE] = 1.0;
  }
  if (f->record && fw_mod(step, f->control_steps) == 0) {
    double row = floor(step / f->control_steps) - f->record_first;  // period p: p - first
    if (row >= 0 && row < f->record_rows) {
      size_t columns = (size_t)m->nsensordata;
      memcpy(f->record + (size_t)row * columns, d->sensordata, sizeof(double) * columns);
    }
  }
}

//---------------------------------- for the tests ------------------------------------------------

// what the host needs of an instance (rover_sim.firmware.attach.Firmware): into out[19], the
// wheel count, servo_steps, control_steps and window, then the Layout's offsets in its field
// order; 0, or -1 if the instance is not a started firmware
int rover_firmware_instance(const mjData* d, int instance, int* out) {
  const Firmware* f = (const Firmware*)d->plugin_data[instance];
  if (!f) return -1;
  int head[4] = {f->n, f->servo_steps, f->control_steps, f->window};
  memcpy(out, head, sizeof(head));
  memcpy(out + 4, &f->at, sizeof(Layout));
  return 0;
}

// lend the instance rows (nrows x nsensordata, row-major) for the sensordata at the end of
// control periods first .. first + nrows - 1 (periods counted from the start, 1 the first);
// rows NULL ends the record. 0, or -1 without a firmware.
int rover_firmware_record(mjData* d, int instance, double* rows, int nrows, double first) {
  Firmware* f = (Firmware*)d->plugin_data[instance];
  if (!f) return -1;
  f->record = nrows > 0 ? rows : NULL;
  f->record_rows = f->record ? nrows : 0;
  f->record_first = first;
  return 0;
}

// one servo cycle of the instance's law on a state buffer (its command and sample set): the
// compiled law alone, for tests/test_firmware_plugin.py's comparison with controllers/
int rover_firmware_cycle(const mjData* d, int instance, double* state) {
  const Firmware* f = (const Firmware*)d->plugin_data[instance];
  if (!f) return -1;
  fw_cycle(f, state);
  return 0;
}

mjPLUGIN_LIB_INIT(rover_sim_firmware) {
  for (int i = 0; i < NNUMBER; i++) ATTRIBUTES[3 + i] = NUMBERS[i].name;
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = "rover_sim.firmware";
  plugin.capabilityflags = mjPLUGIN_PASSIVE;
  plugin.nattribute = NNUMBER + 3;
  plugin.attributes = ATTRIBUTES;
  plugin.nstate = fw_nstate;
  plugin.init = fw_init;
  plugin.destroy = fw_destroy;
  plugin.reset = fw_reset;
  plugin.compute = fw_compute;
  plugin.advance = fw_advance;
  mjp_registerPlugin(&plugin);
}
