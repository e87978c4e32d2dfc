/* The foothold walker's compiled single-support ticks (hand-written; the dynamics come from the generated
 * pinned_dynamics.c, included below so the compiler sees one unit). The timed gait's own fast path is the
 * numba-compiled kernels of crane_dynamics/kernels (one source with the reference backend); the timed
 * gait's reference and joint controllers here (timed_torque, joint_torque) remain because foothold.c runs
 * them: its start-up steps are the timed gait, its stance legs PD or HF.
 *
 * A tick is one control period of the reference simulator (crane_dynamics/simulator.py): controller
 * torque, torque limits, pinned torques, ground force at the start of the period, RK4 (or semi-implicit
 * Euler) on the ABA, swing clearance and arming, ground force at the end, joint speeds, falls. The
 * compiled loop commits only quiet ticks: at the first tick where any guard could fire (a touchdown, a
 * force, speed or fall check within a small margin of its bound, a non-finite state, the time limit)
 * it stops *before* committing, and Python runs that tick with the reference code, which decides. */
#include <math.h>
#include <stddef.h>
#include <string.h>
#include "pinned_dynamics.c"

#define CRANE_ABI 2
#define NQ CRANE_NV

/* Stop codes returned in WalkerState.stop. */
enum { STOP_NONE = 0, STOP_MAX_TICKS = 1, STOP_GUARD = 2, STOP_TIME = 3 };

typedef struct {
    double control_dt_s, substep_s;
    int substeps, integrator; /* 0: rk4, 1: semi-implicit Euler */
    double max_time_s, arm_height_m, min_hip_height_m, max_pitch_rad, miss_depth_m, scuff_depth_m;
    double friction_mu, min_normal_force_n;
    int enforce_torque_limits, stop_on_physics;
    double torque_limit_nm[4], speed_limit_radps[4];
    double lowest_support_m;
    /* Margins inside which a guard is left to the reference code. */
    double force_margin_n, length_margin_m, angle_margin_rad, speed_margin_radps;
    /* Coordinate maps per stance (row-major): joints = relabel_inv @ qp, tau_p = torque_map @ tau,
     * tau = joint_from_pinned @ g. */
    double relabel_inv[2][25], torque_map[2][20], joint_from_pinned[2][20];
    int swing_foot_frame, stance_knee_frame, hip_frame, swing_knee_frame;
} SimParams;

typedef struct {
    const double *breaks_m; /* sorted, n_breaks */
    const double *heights_m; /* n_breaks + 1; -inf: a gap */
    int n_breaks;
} TerrainTable;

/* A joint-level controller: PD (kind 0) or the HF law's bilinear fast path (kind 1,
 * crane_dynamics/controllers/hf.py HFController.torque). */
typedef struct {
    int kind;
    double kp[4], kd[4], limit_nm[4];
    double scale_e[4], scale_de[4], slope_e[4], slope_de[4];
    double coef[4][16][4];
} JointCtrl;

typedef struct {
    double step_time_s, torso_lean_rad, stance_knee_rad, step_angle_rad, swing_knee_peak_rad;
    double swing_knee_end_rad, target_speed_mps, speed_gain_rad_per_mps;
    int gravity_compensation;
    JointCtrl ctrl;
    double shank_m, thigh_m;
} TimedGaitParams;

typedef struct {
    double qp[NQ], vp[NQ];
    double t_s, step_start_s;
    double stance_foot_xz[2];
    double swing_thigh_start_rad, swing_knee_start_rad;
    int stance, armed, stop;
} WalkerState;

int crane_abi_version(void) { return CRANE_ABI; }

void crane_aba_force(const double *q, const double *v, const double *tau, double *a, double *f)
{
    crane_aba(q, v, tau, a, f);
}

void crane_rnea_torque(const double *q, const double *v, const double *a, double *tau)
{
    crane_rnea(q, v, a, tau);
}

void crane_gravity_torque(const double *q, double *g) { crane_gravity(q, g); }

void crane_frame_positions(const double *q, double *xz) { crane_frames(q, xz); }

static double terrain_height(const TerrainTable *terrain, double x)
{
    /* bisect_right: the number of breaks <= x. */
    int lo = 0, hi = terrain->n_breaks;
    while (lo < hi) {
        int mid = (lo + hi) / 2;
        if (terrain->breaks_m[mid] <= x) lo = mid + 1; else hi = mid;
    }
    return terrain->heights_m[lo];
}

static void rk4(double *q, double *v, const double *tau, double h, const double *a_start)
{
    double a1[NQ], a2[NQ], a3[NQ], a4[NQ], f[2], qs[NQ], v2[NQ], v3[NQ], v4[NQ];
    const double hh = 0.5 * h, h6 = h / 6.0;
    if (a_start) memcpy(a1, a_start, sizeof a1); else crane_aba(q, v, tau, a1, f);
    for (int i = 0; i < NQ; ++i) { v2[i] = v[i] + hh * a1[i]; qs[i] = q[i] + hh * v[i]; }
    crane_aba(qs, v2, tau, a2, f);
    for (int i = 0; i < NQ; ++i) { v3[i] = v[i] + hh * a2[i]; qs[i] = q[i] + hh * v2[i]; }
    crane_aba(qs, v3, tau, a3, f);
    for (int i = 0; i < NQ; ++i) { v4[i] = v[i] + h * a3[i]; qs[i] = q[i] + h * v3[i]; }
    crane_aba(qs, v4, tau, a4, f);
    for (int i = 0; i < NQ; ++i) {
        q[i] = q[i] + h6 * (v[i] + 2.0 * (v2[i] + v3[i]) + v4[i]);
        v[i] = v[i] + h6 * (a1[i] + 2.0 * (a2[i] + a3[i]) + a4[i]);
    }
}

static void euler(double *q, double *v, const double *tau, double h, const double *a_start)
{
    double a[NQ], f[2];
    if (a_start) memcpy(a, a_start, sizeof a); else crane_aba(q, v, tau, a, f);
    for (int i = 0; i < NQ; ++i) { v[i] = v[i] + h * a[i]; q[i] = q[i] + h * v[i]; }
}

/* n steps of length h with constant pinned torques, in place; a_start: accelerations at the start or
 * NULL (as HybridSimulator.integrate). */
void crane_integrate(double *q, double *v, const double *tau, double h, int n, int integrator,
                     const double *a_start)
{
    for (int k = 0; k < n; ++k) {
        if (integrator == 0) rk4(q, v, tau, h, k == 0 ? a_start : 0);
        else euler(q, v, tau, h, k == 0 ? a_start : 0);
    }
}

static void integrate_duration(const SimParams *p, double *q, double *v, const double *tau, double duration,
                               const double *a_start)
{
    int n = (int)ceil(duration / p->substep_s - 1e-9);
    if (n < 1) n = 1;
    crane_integrate(q, v, tau, duration / n, n, p->integrator, a_start);
}

static double swing_clearance(const TerrainTable *terrain, const SimParams *p, const double *q, const double *foot)
{
    double frames[2 * CRANE_NFRAMES];
    crane_frames(q, frames);
    const double sx = foot[0] + frames[2 * p->swing_foot_frame];
    const double sz = foot[1] + frames[2 * p->swing_foot_frame + 1];
    return sz - terrain_height(terrain, sx);
}

/* HybridSimulator._locate_touchdown: bisection on the step length, the smallest h in (0, dt] with a
 * clearance <= 0; writes the state at h and returns h. */
double crane_locate_touchdown(const SimParams *p, const TerrainTable *terrain, const double *q0, const double *v0,
                              const double *tau_p, const double *a_start, const double *foot, double *q_out,
                              double *v_out)
{
    double lo = 0.0, hi = p->control_dt_s;
    for (int k = 0; k < 60; ++k) {
        const double mid = 0.5 * (lo + hi);
        if (mid <= lo || mid >= hi) break;
        memcpy(q_out, q0, NQ * sizeof(double));
        memcpy(v_out, v0, NQ * sizeof(double));
        integrate_duration(p, q_out, v_out, tau_p, mid, a_start);
        if (swing_clearance(terrain, p, q_out, foot) > 0.0) lo = mid; else hi = mid;
    }
    memcpy(q_out, q0, NQ * sizeof(double));
    memcpy(v_out, v0, NQ * sizeof(double));
    integrate_duration(p, q_out, v_out, tau_p, hi, a_start);
    return hi;
}

static void matvec(const double *m, int rows, int cols, const double *x, double *y)
{
    for (int r = 0; r < rows; ++r) {
        double s = 0.0;
        for (int c = 0; c < cols; ++c) s += m[r * cols + c] * x[c];
        y[r] = s;
    }
}

static void minimum_jerk(double s, double *b, double *db)
{
    if (s >= 1.0) { *b = 1.0; *db = 0.0; return; }
    if (s <= 0.0) { *b = 0.0; *db = 0.0; return; }
    const double s2 = s * s;
    *b = s2 * s * (10.0 - 15.0 * s + 6.0 * s2);
    *db = 30.0 * s2 * ((1.0 - s) * (1.0 - s));
}

static void joint_torque(const JointCtrl *c, const double *q, const double *v, const double *q_ref,
                         const double *v_ref, double *tau)
{
    for (int j = 0; j < 4; ++j) {
        double t;
        if (c->kind == 0) {
            t = c->kp[j] * (q_ref[j] - q[j]) + c->kd[j] * (v_ref[j] - v[j]);
        } else {
            const double u = (q_ref[j] - q[j]) * c->scale_e[j] + 2.0;
            const double w = (v_ref[j] - v[j]) * c->scale_de[j] + 2.0;
            const double uc = u < 0.0 ? 0.0 : (u > 4.0 ? 4.0 : u);
            const double wc = w < 0.0 ? 0.0 : (w > 4.0 ? 4.0 : w);
            int i = (int)uc, k = (int)wc;
            if (i > 3) i = 3;
            if (k > 3) k = 3;
            const double fu = uc - i, fw = wc - k;
            const double *cf = c->coef[j][4 * i + k];
            t = cf[0] + cf[1] * fu + fw * (cf[2] + cf[3] * fu) + c->slope_e[j] * (u - uc) + c->slope_de[j] * (w - wc);
        }
        const double lim = c->limit_nm[j];
        tau[j] = t > lim ? lim : (t < -lim ? -lim : t);
    }
}

static void add_gravity_compensation(const SimParams *p, const WalkerState *st, double *tau)
{
    double grav[NQ], gj[4];
    crane_gravity(st->qp, grav);
    grav[0] = 0.0;
    matvec(p->joint_from_pinned[st->stance], 4, NQ, grav, gj);
    for (int j = 0; j < 4; ++j) tau[j] = tau[j] + gj[j];
}

/* TimedGait.reference (crane_dynamics/gait.py). */
static void timed_reference(const SimParams *p, const TimedGaitParams *g, const WalkerState *st,
                            const double *joints, const double *rates, double *q_ref, double *v_ref)
{
    static const int legs[2][2] = {{0, 1}, {2, 3}};
    (void)p;
    const double pitch = joints[0], pitch_rate = rates[0];
    const int hip_s = legs[st->stance][0], knee_s = legs[st->stance][1];
    const int hip_w = legs[1 - st->stance][0], knee_w = legs[1 - st->stance][1];
    const double T = g->step_time_s, s = (st->t_s - st->step_start_s) / T;
    double blend, dblend;
    minimum_jerk(s, &blend, &dblend);
    const double a = st->qp[0], da = st->vp[0];
    const double hip_velocity_x = g->shank_m * cos(a) * da + g->thigh_m * cos(a + st->qp[1]) * (da + st->vp[1]);
    const double end_angle = -(g->step_angle_rad + g->speed_gain_rad_per_mps * (hip_velocity_x - g->target_speed_mps));
    const double thigh0 = st->swing_thigh_start_rad;
    const double thigh_ref = thigh0 + (end_angle - thigh0) * blend;
    const double thigh_rate_ref = (end_angle - thigh0) * dblend / T;
    double bump = 0.0, dbump = 0.0;
    if (s < 1.0) {
        const double sn = sin(M_PI * s);
        bump = sn * sn;
        dbump = M_PI * sin(2 * M_PI * s);
    }
    const double k0 = st->swing_knee_start_rad, k1 = g->swing_knee_end_rad;
    const double knee_ref = k0 + (k1 - k0) * blend + g->swing_knee_peak_rad * bump;
    const double knee_rate_ref = ((k1 - k0) * dblend + g->swing_knee_peak_rad * dbump) / T;
    q_ref[hip_s] = joints[1 + hip_s] + (pitch - g->torso_lean_rad);
    v_ref[hip_s] = rates[1 + hip_s] + pitch_rate;
    q_ref[knee_s] = g->stance_knee_rad;
    v_ref[knee_s] = 0.0;
    q_ref[hip_w] = thigh_ref - pitch;
    v_ref[hip_w] = thigh_rate_ref - pitch_rate;
    q_ref[knee_w] = knee_ref;
    v_ref[knee_w] = knee_rate_ref;
}

/* TimedGait.torque: reference, joint controller, gravity compensation; q_ref out for the log. */
static void timed_torque(const SimParams *p, const TimedGaitParams *g, const WalkerState *st, double *tau,
                         double *q_ref)
{
    double joints[NQ], rates[NQ], v_ref[4];
    matvec(p->relabel_inv[st->stance], NQ, NQ, st->qp, joints);
    matvec(p->relabel_inv[st->stance], NQ, NQ, st->vp, rates);
    timed_reference(p, g, st, joints, rates, q_ref, v_ref);
    joint_torque(&g->ctrl, joints + 1, rates + 1, q_ref, v_ref, tau);
    if (g->gravity_compensation) add_gravity_compensation(p, st, tau);
}

/* 1 when a ground force is inside the margin of a violation (the reference code decides). */
static int force_near_violation(const SimParams *p, const double *f)
{
    if (!p->stop_on_physics) return 0;
    if (!(f[1] >= p->min_normal_force_n + p->force_margin_n)) return 1;
    return fabs(f[0]) > p->friction_mu * f[1] - p->force_margin_n;
}

static int speed_near_limit(const SimParams *p, const double *vp, int stance)
{
    if (!p->stop_on_physics) return 0;
    double rates[NQ];
    matvec(p->relabel_inv[stance], NQ, NQ, vp, rates);
    for (int j = 0; j < 4; ++j)
        if (fabs(rates[1 + j]) > p->speed_limit_radps[j] - p->speed_margin_radps) return 1;
    return 0;
}

/* HybridSimulator._check_failure, with margins. */
static int fall_near(const SimParams *p, const TerrainTable *terrain, const double *qp, const double *foot,
                     const double *frames)
{
    const double pitch = qp[0] + qp[1] + qp[2];
    if (fabs(pitch) > p->max_pitch_rad - p->angle_margin_rad) return 1;
    const double *hip = frames + 2 * p->hip_frame;
    if (hip[1] < p->min_hip_height_m + p->length_margin_m) return 1;
    const int knees[2] = {p->stance_knee_frame, p->swing_knee_frame};
    for (int k = 0; k < 2; ++k) {
        const double kx = foot[0] + frames[2 * knees[k]], kz = foot[1] + frames[2 * knees[k] + 1];
        if (kz < terrain_height(terrain, kx) + p->length_margin_m) return 1;
    }
    const double sx = foot[0] + frames[2 * p->swing_foot_frame], sz = foot[1] + frames[2 * p->swing_foot_frame + 1];
    if (sz < p->lowest_support_m - p->miss_depth_m + p->length_margin_m) {
        /* A gap near the foot (either side of the margin) is for the reference code to judge. */
        if (!isfinite(terrain_height(terrain, sx - p->length_margin_m))) return 1;
        if (!isfinite(terrain_height(terrain, sx + p->length_margin_m))) return 1;
    }
    return 0;
}

/* A compiled controller: the joint torque (4) for the state, its log (q_ref, phase), and whether the
 * tick must go to the reference code instead (non-zero). It may change its own state `cstate`, a copy
 * that the loop keeps only when the tick is committed. */
typedef int (*controller_fn)(const SimParams *p, const void *params, const WalkerState *st, void *cstate,
                             double *tau, double *q_ref, double *phase);

#define CSTATE_MAX 1024

/* Up to max_ticks quiet ticks from *st (updated in place). Per committed tick k: rec_t[k], rec_qp[5k..],
 * rec_vp[5k..], rec_tau[4k..] (the sample at its end and the joint torque held over it), rec_force[2k..]
 * (the ground force at its start), rec_qref[4k..] and rec_phase[k] (the controller's log, if not NULL).
 * Returns the number committed; st->stop says why it stopped. */
static int run_ticks(const SimParams *p, const TerrainTable *terrain, controller_fn controller, const void *params,
                     void *cstate, int cstate_size, WalkerState *st, int max_ticks, double *rec_t, double *rec_qp,
                     double *rec_vp, double *rec_tau, double *rec_force, double *rec_qref, double *rec_phase)
{
    double tau[4], tau_p[NQ], a_start[NQ], f_start[2], f[2], q[NQ], v[NQ], frames[2 * CRANE_NFRAMES], a_end[NQ];
    double q_ref[4], phase;
    unsigned char scratch[CSTATE_MAX];
    const double dt = p->control_dt_s;
    int k = 0;
    st->stop = STOP_MAX_TICKS;
    if (cstate_size > CSTATE_MAX) { st->stop = STOP_GUARD; return 0; }
    for (; k < max_ticks; ++k) {
        if (!(st->t_s < p->max_time_s - 1e-12 - 1e-9)) { st->stop = STOP_TIME; break; }
        if (cstate_size) memcpy(scratch, cstate, cstate_size);
        if (controller(p, params, st, scratch, tau, q_ref, &phase)) { st->stop = STOP_GUARD; break; }
        if (p->enforce_torque_limits)
            for (int j = 0; j < 4; ++j) {
                const double lim = p->torque_limit_nm[j];
                tau[j] = tau[j] < -lim ? -lim : (tau[j] > lim ? lim : tau[j]);
            }
        matvec(p->torque_map[st->stance], NQ, 4, tau, tau_p);
        crane_aba(st->qp, st->vp, tau_p, a_start, f_start);
        if (force_near_violation(p, f_start)) { st->stop = STOP_GUARD; break; }
        memcpy(q, st->qp, sizeof q);
        memcpy(v, st->vp, sizeof v);
        for (int s = 0; s < p->substeps; ++s) {
            if (p->integrator == 0) rk4(q, v, tau_p, p->substep_s, s == 0 ? a_start : 0);
            else euler(q, v, tau_p, p->substep_s, s == 0 ? a_start : 0);
        }
        double sum = 0.0;
        for (int i = 0; i < NQ; ++i) sum += q[i] + v[i];
        if (!isfinite(sum)) { st->stop = STOP_GUARD; break; }
        crane_frames(q, frames);
        const double sx = st->stance_foot_xz[0] + frames[2 * p->swing_foot_frame];
        const double sz = st->stance_foot_xz[1] + frames[2 * p->swing_foot_frame + 1];
        const double gap = sz - terrain_height(terrain, sx);
        int armed = st->armed;
        if (!armed) {
            if (gap < -p->scuff_depth_m + p->length_margin_m) { st->stop = STOP_GUARD; break; }
            if (fabs(gap - p->arm_height_m) <= p->length_margin_m) { st->stop = STOP_GUARD; break; }
            armed = gap > p->arm_height_m;
        }
        if (armed && gap <= p->length_margin_m) { st->stop = STOP_GUARD; break; }
        if (p->stop_on_physics) {
            crane_aba(q, v, tau_p, a_end, f);
            if (force_near_violation(p, f)) { st->stop = STOP_GUARD; break; }
        }
        if (speed_near_limit(p, v, st->stance)) { st->stop = STOP_GUARD; break; }
        if (fall_near(p, terrain, q, st->stance_foot_xz, frames)) { st->stop = STOP_GUARD; break; }
        /* Commit. */
        if (cstate_size) memcpy(cstate, scratch, cstate_size);
        memcpy(rec_force + 2 * k, f_start, sizeof f_start);
        if (rec_qref) memcpy(rec_qref + 4 * k, q_ref, sizeof q_ref);
        if (rec_phase) rec_phase[k] = phase;
        memcpy(st->qp, q, sizeof q);
        memcpy(st->vp, v, sizeof v);
        st->t_s = st->t_s + dt;
        st->armed = armed;
        rec_t[k] = st->t_s;
        memcpy(rec_qp + NQ * k, q, sizeof q);
        memcpy(rec_vp + NQ * k, v, sizeof v);
        memcpy(rec_tau + 4 * k, tau, sizeof tau);
    }
    return k;
}

#include "foothold.c"
