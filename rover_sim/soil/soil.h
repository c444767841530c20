// rover_sim.soil -- what the plugin's two parts share: the named slots of its state and sensor,
// its soil parameters with their ranges, and the plugin's own data. soil.c is the MuJoCo plugin
// (configuration, callbacks, the state's advance); wheel.c is the terramechanics of one wheel.
//
// The slot and parameter lists are X-macros, so each is written once in C; rover_sim/soil/attach.py
// and rover_sim/soil/presets.py name the same slots and parameters in Python, and
// tests/test_soil.py reads the compiled lists (rover_soil_* below) and compares them.

#ifndef ROVER_SIM_SOIL_H_
#define ROVER_SIM_SOIL_H_

#include <math.h>

#include <mujoco/mujoco.h>

#define MAX_WHEELS 16
#define MAX_GRID_NODES 10000000  // the rut grid's nodes at most (80 MB of state per mjData)

// The plugin state of one wheel (NSTATE_WHEEL doubles each, before the rut grid), attach.py's
// WHEEL_STATE_NAMES: the relaxed longitudinal slip u and lateral slip q (travel frame), the
// travel direction (+1 / -1), the cosine of the last step's entry angle (0: no contact), the
// normal load the tyre's MuJoCo contacts (the floor under the sand) carried in their last step
// in contact, N (kept only while the floor's breakaway is on: floor_breakaway_ratio > 1, else 0),
// and the distance travelled against the travel direction since it last went along it, m.
#define WHEEL_STATE_SLOTS(X) \
  X(ST_SLIP, "slip")         \
  X(ST_LATERAL_SLIP, "lateral_slip") \
  X(ST_DIRECTION, "travel_direction") \
  X(ST_ENTRY_COS, "entry_cos") \
  X(ST_FLOOR_LOAD, "floor_load") \
  X(ST_REVERSE, "reverse_travel")

// The sensor's columns of one wheel (NSENSOR_WHEEL each), attach.py's SENSOR_COLUMNS: normal
// load N, longitudinal force N (+ forward), lateral force N (+ wheel's left), soil torque about
// the axle N m (+ with forward rolling), sinkage m, slip ratio, slip angle rad.
#define SENSOR_SLOTS(X)        \
  X(SE_LOAD, "load")           \
  X(SE_FX, "fx")               \
  X(SE_FY, "fy")               \
  X(SE_TORQUE, "torque")       \
  X(SE_SINKAGE, "sinkage")     \
  X(SE_SLIP, "slip")           \
  X(SE_SLIP_ANGLE, "slip_angle")

#define SLOT_ENUM(id, name) id,
enum WheelState { WHEEL_STATE_SLOTS(SLOT_ENUM) NSTATE_WHEEL };
enum SensorSlot { SENSOR_SLOTS(SLOT_ENUM) NSENSOR_WHEEL };

// The soil parameters, plugin attributes of the same names: unit, accepted range [low, high]
// (INFINITY: none) and whether each end is open, as presets.py's PARAMETERS checks them.
#define SOIL_PARAMETERS(X)                                             \
  X(P_BEKKER_N, "bekker_n", "", 0.0, 2.0, 1, 0)                        \
  X(P_BEKKER_KC, "bekker_kc", "N/m^(n+1)", 0.0, INFINITY, 0, 0)        \
  X(P_BEKKER_KPHI, "bekker_kphi", "N/m^(n+2)", 0.0, INFINITY, 1, 0)    \
  X(P_COHESION, "cohesion_pa", "Pa", 0.0, INFINITY, 0, 0)              \
  X(P_FRICTION_ANGLE, "friction_angle_deg", "deg", 0.0, 60.0, 0, 1)    \
  X(P_SHEAR_MODULUS, "shear_modulus_m", "m", 0.0, INFINITY, 1, 0)      \
  X(P_WONG_C1, "wong_c1", "", 0.0, 1.0, 0, 0)                          \
  X(P_WONG_C2, "wong_c2", "", 0.0, 1.0, 0, 0)                          \
  X(P_LATERAL_MODULUS, "lateral_modulus_m", "m", 0.0, INFINITY, 1, 0)  \
  X(P_DENSITY, "soil_density_kg_m3", "kg/m^3", 0.0, INFINITY, 1, 0)    \
  X(P_HUMP_RESIDUAL, "hump_residual", "", 0.0, 1.0, 1, 0)              \
  X(P_HUMP_PEAK, "hump_peak_m", "m", 0.0, INFINITY, 1, 0)              \
  X(P_COMPACTION, "compaction_m", "m", 0.0, INFINITY, 1, 0)            \
  X(P_INITIAL_COMPACTION, "initial_compaction", "", 0.0, 1.0, 0, 0)    \
  X(P_ELASTIC_MODULUS, "elastic_modulus_pa_m", "Pa/m", 0.0, INFINITY, 1, 0) \
  X(P_DAMPING, "damping_pa_s_m", "Pa s/m", 0.0, INFINITY, 0, 0)        \
  X(P_ROLLING_SPEED, "rolling_speed_m_s", "m/s", 0.0, INFINITY, 1, 0)  \
  X(P_FLOOR_BREAKAWAY, "floor_breakaway_ratio", "", 1.0, 1.5, 0, 0)    \
  X(P_FLOOR_STRIBECK, "floor_stribeck_speed_m_s", "m/s", 0.001, 0.1, 0, 0)

#define PARAMETER_ENUM(id, name, unit, low, high, low_open, high_open) id,
enum SoilParameter { SOIL_PARAMETERS(PARAMETER_ENUM) NPARAMETER };

// The rut grid's cell (the fifth word of 'grid'), presets.py's rut_cell_m: [0.005, 0.05] m
#define CELL_MIN 0.005
#define CELL_MAX 0.05

#define NQ 3  // Gauss-Legendre nodes per region (front, rear): < 0.2 % quadrature error against
              // adaptive quadrature, LLL and LETE sand, theta_f <= 1
#define SHEAR_TABLE 2048  // shear fraction tabulated over j / K in [0, SHEAR_X_MAX)
#define SHEAR_X_MAX 16.0
#define SHEAR_STEP (SHEAR_X_MAX / SHEAR_TABLE)

typedef struct {
  double n, kc, kphi, c, tanphi, K, c1, c2, Ky, rho_g, Kr, Kw, A_hump, compaction_m,
         initial_compaction, Ke, damping, v_roll, D1, D2;
  double breakaway, inv_v_stribeck;  // the floor's mu_s / mu_k and 1 / its Stribeck speed
  double bull_c, bull_h2;  // R_b = bull_c h + bull_h2 h^2 (Ishigami's D1 c, D1 D2 rho g / 2)
  double inv_K, inv_Kw, inv_Ky, inv_Kwy, inv_compaction, inv_Ke, inv_v_roll;
} Soil;

typedef struct {
  int body, jnt, geom;  // the wheel's body, hinge and tyre geom
  double r, b, inv_r, k;  // radius, width (m), 1/r, Bekker's k = k_c / b + k_phi
} Wheel;

typedef struct {        // what compute found for a wheel, for the sensor and for advance
  double out[NSENSOR_WHEEL];
  double bottom[3], ex[3];  // rim bottom point (world) and travel-frame forward axis
  double rebound;           // elastic rebound of the rut at the bottom, m
  double centre[3], axle[3];  // wheel centre and axle (world) at the step's start
  double rim_speed, hub_speed, chord, entry;  // at the step's start; entry: cos theta_f
  int contact;
  int refused;              // the wheel's state was not finite: no force, states restart
} WheelOut;

typedef struct {
  int nwheel;
  double janosi[SHEAR_TABLE + 2], hump[SHEAR_TABLE + 2];  // tau / tau_max at j / K = k * step
  Wheel wheel[MAX_WHEELS];
  Soil soil;
  int nx, ny;
  double x0, y0, cell, inv_cell, floor_z;
  double* h0;           // initial surface height at the grid nodes (from the heightfield), m
  WheelOut wo[MAX_WHEELS];
  int warned;           // a refused state was reported (once per mjData)
} Plugin;

// wheel.c: the soil's wrench on wheel w into d->qfrc_passive and its read-outs into p->wo[w],
// given the rut grid zp and the wheel's NSTATE_WHEEL states st
void wheel_forces(const mjModel* m, mjData* d, Plugin* p, int w, const double* zp,
                  const double* st);
// wheel.c: the shear curves of p->soil, tabulated
void make_tables(Plugin* p);
// wheel.c: the floor's breakaway on wheel w (the static grip above the sliding friction of its
// MuJoCo contacts), into d->qfrc_passive, from its states st; and the normal load its contacts
// carry now (after the constraint solver), N
void floor_breakaway(const mjModel* m, mjData* d, const Plugin* p, int w, const double* st);
double floor_load(const mjModel* m, const mjData* d, const Plugin* p, int w);

#endif  // ROVER_SIM_SOIL_H_
