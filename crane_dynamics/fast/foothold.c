/* The foothold walker's control law (crane_rl/walking/walker.py FootholdGait) for the compiled ticks: start-up
 * steps on the timed reference, then foothold steps: hip state and its low-pass, swing phase, swing-foot
 * point (swing_point), reach clip, the swing leg's IK (the box-QP iteration of crane_ik.solve, or the
 * closed form), the velocity feed-forward, the stance knee's step-down blend, the post-impact transition,
 * the joint controllers, gravity compensation and the contact filter's feasibility check. Included by
 * tick.c. A tick goes back to the reference code when the IK would need its saddle probe or fails, or
 * when the contact filter would change the torque. */

#define MLP_MAX_LAYERS 4
#define MLP_MAX_WIDTH 512
#define MLP_MAX_INPUTS 8

/* A corrector network: x = input / obs_scale, (W x + b, ReLU) ..., W x + b, dq_max tanh
 * (crane_rl.learning.corrector.Corrector.raw). */
typedef struct {
    int n_inputs, n_layers;
    int rows[MLP_MAX_LAYERS], cols[MLP_MAX_LAYERS];
    const double *weight[MLP_MAX_LAYERS], *bias[MLP_MAX_LAYERS];
    double obs_scale[MLP_MAX_INPUTS], dq_max[2];
} Mlp;

/* HFCDDPG's swing-leg correction (crane_rl.walking.hfcddpg.SwingLegCorrection with a QuadrantCorrector): one
 * network per quadrant of the deviation (training states 1..4), the constraint layer, the joint limits. */
typedef struct {
    int on;
    Mlp net[4];
    double lower_rad[4], upper_rad[4];
} Correction;

/* HFCDDPG-CL's residual (crane_rl.walking.residual.ResidualCorrection without a training callback): a decision of
 * the policy every decision_period_ticks (or when the swing leg changes) on the scaled observation, held
 * between decisions, the constraint layer every tick. */
typedef struct {
    int on, decision_period_ticks;
    int external; /* decisions come from outside (a TorchRL env): every decision tick is handed to Python */
    Mlp net;
    double lower_rad[4], upper_rad[4];
    double dq_max[2], obs_scale[7], max_phase;
} Residual;

/* A planar two-link leg's box-QP IK (crane_ik.solve._iterate with a box-QP method): foot relative to the
 * hip p = (-l1 sin(phi) - l2 sin(phi + qk), -l1 cos(phi) - l2 cos(phi + qk)), phi = pitch + qh. */
typedef struct {
    double thigh_m, shank_m;
    int max_iterations;
    double damping, lm_damping, tolerance_m, stall_rad, reach_tolerance_m;
    double lower[2], upper[2];
} LegIk;

/* What an IK solve ended with (crane_ik.solve.SolveStatus: 0 converged, 1 max-iterations, 2 reached). */
typedef struct {
    int status, iterations;
    double error_m, foot[2];
} IkOutcome;

typedef struct {
    TimedGaitParams startup;
    JointCtrl stance_ctrl[2];
    int startup_steps;
    double xfrac, apex_phase, descent_m_per_phase;
    int smooth_swing;
    double lift_phase, lift_time_s, max_reach_fraction, jacobian_damping;
    double stance_knee_rad, step_down_knee_end_phase, step_down_knee_release;
    double transition_time_s, feedforward_filter_s;
    int gravity_compensation;
    double thigh_m, shank_m;
    int ik_closed_form;
    LegIk ik[2]; /* per swing leg */
    int filter_on;
    double filter_min_normal_force_n, filter_mu, filter_speed_fraction;
    Correction correction;
    Residual residual;
} FootholdParams;

typedef struct {
    int step_index;
    double start_x, start_z, target_x, target_z, apex_z, hip_x0, hip_travel, lean_rad, knee_extra;
    int has_lp;
    double lp_x, lp_z;
    int has_offset;
    double delta[4], eps[4];
    double ik_q[2];
    double last_increment[2];
    /* the residual's held decision (ResidualCorrection._ticks, _stance (-1: none), raw_increment_rad) and
     * the step's desired speed (the observation's speed error) */
    int residual_ticks, residual_stance;
    double raw_increment[2], desired_speed_mps;
    int ik_outcomes[3]; /* IK solves that ended converged, at max-iterations, reached (IkOutcome.status) */
    int handover; /* why the last declined tick went back: 1 IK, 2 contact filter, 3 an external decision */
} FootholdState;

/* Corrector.raw: the network's increment [rad] for a deviation d (2) [rad]. */
static void mlp_raw(const Mlp *m, const double *input, double *out)
{
    double a[MLP_MAX_WIDTH], b[MLP_MAX_WIDTH];
    for (int i = 0; i < m->n_inputs; ++i) a[i] = input[i] / m->obs_scale[i];
    for (int k = 0; k < m->n_layers; ++k) {
        const double *w = m->weight[k], *bias = m->bias[k];
        for (int r = 0; r < m->rows[k]; ++r) {
            double acc = 0.0;
            for (int c = 0; c < m->cols[k]; ++c) acc += w[r * m->cols[k] + c] * a[c];
            acc = acc + bias[r];
            b[r] = (k < m->n_layers - 1 && acc < 0.0) ? 0.0 : acc;
        }
        memcpy(a, b, sizeof(double) * m->rows[k]);
    }
    out[0] = m->dq_max[0] * tanh(a[0]);
    out[1] = m->dq_max[1] * tanh(a[1]);
}

/* constrain_increment_np: clip the raw increment to +-dq_max, then the state to [low, high]. */
static double constrain_increment(double state, double raw, double dq, double low, double high)
{
    double limited = raw > -dq ? raw : -dq;
    limited = dq < limited ? dq : limited;
    double x = state + limited;
    x = low > x ? low : x;
    x = high < x ? high : x;
    return x - state;
}

/* ResidualCorrection.decision_due: a new decision every decision_period_ticks, and when the swing leg changes. */
static int residual_decision_due(const Residual *r, const FootholdState *w, int stance)
{
    return stance != w->residual_stance || w->residual_ticks % r->decision_period_ticks == 0;
}

/* ResidualCorrection.__call__ with residual_observation: the command for the swing leg. */
static void residual_swing_leg(const Residual *r, FootholdState *w, const WalkerState *st, const double *joints,
                               const double *rates, const double *v_ref, double phase, double hip_velocity_x,
                               int hip_w, int knee_w, const double *q_ref, double *command)
{
    const int idx[2] = {hip_w, knee_w};
    double ref[2], d[2];
    for (int k = 0; k < 2; ++k) {
        ref[k] = q_ref[idx[k]];
        d[k] = joints[1 + idx[k]] - ref[k];
    }
    if (residual_decision_due(r, w, st->stance)) {
        w->residual_ticks = 0;
        w->residual_stance = st->stance;
        double ph = phase < 0.0 ? 0.0 : phase;
        ph = ph > r->max_phase ? r->max_phase : ph;
        const double obs[7] = {
            d[0], d[1], rates[1 + hip_w] - v_ref[hip_w], rates[1 + knee_w] - v_ref[knee_w], ph,
            hip_velocity_x - w->desired_speed_mps, joints[0] - w->lean_rad,
        };
        double scaled[7];
        for (int i = 0; i < 7; ++i) scaled[i] = obs[i] / r->obs_scale[i];
        mlp_raw(&r->net, scaled, w->raw_increment);
    }
    w->residual_ticks += 1;
    memcpy(command, q_ref, 4 * sizeof(double));
    for (int k = 0; k < 2; ++k) {
        const double low = r->lower_rad[idx[k]] - ref[k] + d[k], high = r->upper_rad[idx[k]] - ref[k] + d[k];
        w->last_increment[k] = constrain_increment(d[k], w->raw_increment[k], r->dq_max[k], low, high);
        command[idx[k]] = ref[k] + w->last_increment[k];
    }
}

/* SwingLegCorrection: the command for the swing leg (hip_w, knee_w) from the planned reference. */
static void correct_swing_leg(const Correction *c, const double *joints, int hip_w, int knee_w, const double *q_ref,
                              double *command, double *increment)
{
    const int idx[2] = {hip_w, knee_w};
    double ref[2], d[2], raw[2];
    for (int k = 0; k < 2; ++k) {
        ref[k] = q_ref[idx[k]];
        d[k] = joints[1 + idx[k]] - ref[k];
    }
    const int sh = d[0] >= 0.0, sk = d[1] >= 0.0;
    const int state = sh ? (sk ? 1 : 4) : (sk ? 2 : 3);
    const Mlp *m = &c->net[state - 1];
    mlp_raw(m, d, raw);
    memcpy(command, q_ref, 4 * sizeof(double));
    for (int k = 0; k < 2; ++k) {
        const double low = c->lower_rad[idx[k]] - ref[k] + d[k], high = c->upper_rad[idx[k]] - ref[k] + d[k];
        increment[k] = constrain_increment(d[k], raw[k], m->dq_max[k], low, high);
        command[idx[k]] = ref[k] + increment[k];
    }
}

static void swing_point(const FootholdParams *c, const FootholdState *w, double s, double s_z, double *x,
                        double *z, double *dx, double *dz)
{
    const double x0 = w->start_x, z0 = w->start_z, xt = w->target_x, zt = w->target_z;
    const double xf = c->xfrac;
    double u = s / xf;
    u = u < 0.0 ? 0.0 : (u > 1.0 ? 1.0 : u);
    if (c->smooth_swing) {
        *x = x0 + (xt - x0) * u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
        *dx = (0.0 < s && s < xf) ? (xt - x0) * 30.0 * u * u * ((1.0 - u) * (1.0 - u)) / xf : 0.0;
    } else {
        *x = x0 + (xt - x0) * u * u * (3.0 - 2.0 * u);
        *dx = (0.0 < s && s < xf) ? (xt - x0) * 6.0 * u * (1.0 - u) / xf : 0.0;
    }
    const double sa = c->apex_phase, top = w->apex_z;
    if (s_z < sa && c->smooth_swing) {
        const double ww = (s_z > 0.0 ? s_z : 0.0) / sa;
        *z = z0 + (top - z0) * 0.5 * (1.0 - cos(M_PI * ww));
        *dz = (top - z0) * 0.5 * M_PI * sin(M_PI * ww) / sa;
    } else if (s_z < sa) {
        const double ww = (s_z > 0.0 ? s_z : 0.0) / sa;
        *z = z0 + (top - z0) * sin(0.5 * M_PI * ww);
        *dz = (top - z0) * 0.5 * M_PI * cos(0.5 * M_PI * ww) / sa;
    } else if (s_z <= 1.0 && c->smooth_swing) {
        const double ww = (s_z - sa) / (1.0 - sa);
        const double end_slope = -c->descent_m_per_phase * (1.0 - sa);
        const double w2 = ww * ww, w3 = ww * ww * ww;
        *z = top + (zt - top) * (3.0 * w2 - 2.0 * w3) + end_slope * (w3 - w2);
        *dz = ((zt - top) * (6.0 * ww - 6.0 * w2) + end_slope * (3.0 * w2 - 2.0 * ww)) / (1.0 - sa);
    } else if (s_z <= 1.0) {
        const double ww = (s_z - sa) / (1.0 - sa);
        *z = top + (zt - top) * ww * ww * (3.0 - 2.0 * ww);
        *dz = (zt - top) * 6.0 * ww * (1.0 - ww) / (1.0 - sa);
    } else {
        *z = zt - c->descent_m_per_phase * (s_z - 1.0);
        *dz = -c->descent_m_per_phase;
    }
}

/* Swing foot relative to the hip (world axes) and its Jacobian for hip angle qh (relative to the torso)
 * and knee qk at torso pitch: crane_ik.kinematics.crane_swing_foot_from_hip. */
static void leg_fk(const LegIk *k, double pitch, const double *q, double *p, double J[2][2])
{
    const double phi = pitch + q[0], psi = phi + q[1];
    const double s1 = sin(phi), c1 = cos(phi), s2 = sin(psi), c2 = cos(psi);
    const double lt = k->thigh_m, ls = k->shank_m;
    p[0] = -lt * s1 - ls * s2;
    p[1] = -lt * c1 - ls * c2;
    J[0][0] = -lt * c1 - ls * c2;
    J[0][1] = -ls * c2;
    J[1][0] = lt * s1 + ls * s2;
    J[1][1] = ls * s2;
}

/* argmin 1/2 x'Hx + f'x over lo <= x <= hi for a 2x2 positive definite H (exact: the interior optimum,
 * else the best of the four edges, each a clipped 1-D minimum). */
static void box_qp2(const double H[2][2], const double *f, const double *lo, const double *hi, double *x)
{
    const double det = H[0][0] * H[1][1] - H[0][1] * H[1][0];
    x[0] = (-f[0] * H[1][1] + f[1] * H[0][1]) / det;
    x[1] = (-f[1] * H[0][0] + f[0] * H[1][0]) / det;
    if (x[0] >= lo[0] && x[0] <= hi[0] && x[1] >= lo[1] && x[1] <= hi[1]) return;
    double best = INFINITY;
    for (int i = 0; i < 2; ++i) {
        const int o = 1 - i;
        for (int side = 0; side < 2; ++side) {
            double y[2];
            y[i] = side ? hi[i] : lo[i];
            double yo = -(f[o] + H[o][i] * y[i]) / H[o][o];
            y[o] = yo < lo[o] ? lo[o] : (yo > hi[o] ? hi[o] : yo);
            const double obj = 0.5 * (H[0][0] * y[0] * y[0] + 2.0 * H[0][1] * y[0] * y[1] + H[1][1] * y[1] * y[1])
                               + f[0] * y[0] + f[1] * y[1];
            if (obj < best) { best = obj; x[0] = y[0]; x[1] = y[1]; }
        }
    }
}

/* crane_ik.solve._is_stationary for 2 joints. */
static int ik_stationary(const double J[2][2], const double *e, const double *q, const double *lo, const double *hi,
                         double err)
{
    double d[2], fro = 0.0, m = 0.0;
    for (int j = 0; j < 2; ++j) {
        d[j] = J[0][j] * e[0] + J[1][j] * e[1];
        const int at_lo = q[j] - lo[j] <= 1e-12, at_hi = hi[j] - q[j] <= 1e-12;
        if ((at_lo && d[j] < 0.0) || (at_hi && d[j] > 0.0)) d[j] = 0.0;
        if (fabs(d[j]) > m) m = fabs(d[j]);
    }
    for (int r = 0; r < 2; ++r)
        for (int j = 0; j < 2; ++j) fro += J[r][j] * J[r][j];
    return m <= 1e-9 * (sqrt(fro) * err);
}

/* IKSolver.solve with a box-QP method (crane_ik.solve._iterate, not the paper's full steps): q (2) is
 * the warm start in, the answer out. Returns 0, or 1 when the reference code must decide (a saddle
 * probe, a non-finite step). */
static int ik_solve(const LegIk *k, double pitch, const double *target, double *q_io, IkOutcome *out)
{
    const double *lo = k->lower, *hi = k->upper;
    double q[2] = {q_io[0], q_io[1]}, foot[2], J[2][2], e[2];
    leg_fk(k, pitch, q, foot, J);
    e[0] = target[0] - foot[0];
    e[1] = target[1] - foot[1];
    double err2 = e[0] * e[0] + e[1] * e[1], nu = 1.0;
    const double tol2 = k->tolerance_m * k->tolerance_m;
    int iterations = 0, status = 1;
    for (;;) {
        if (err2 <= tol2) { status = 0; break; }
        if (iterations >= k->max_iterations) break;
        const double lam2 = nu * (k->damping * k->damping + k->lm_damping * err2);
        double H[2][2], f[2], lower[2], upper[2], step[2];
        H[0][0] = J[0][0] * J[0][0] + J[1][0] * J[1][0] + lam2;
        H[0][1] = J[0][0] * J[0][1] + J[1][0] * J[1][1];
        H[1][0] = H[0][1];
        H[1][1] = J[0][1] * J[0][1] + J[1][1] * J[1][1] + lam2;
        f[0] = -(J[0][0] * e[0] + J[1][0] * e[1]);
        f[1] = -(J[0][1] * e[0] + J[1][1] * e[1]);
        for (int j = 0; j < 2; ++j) { lower[j] = lo[j] - q[j]; upper[j] = hi[j] - q[j]; }
        box_qp2(H, f, lower, upper, step);
        for (int j = 0; j < 2; ++j) step[j] = step[j] < lower[j] ? lower[j] : (step[j] > upper[j] ? upper[j] : step[j]);
        iterations++;
        const double step2 = step[0] * step[0] + step[1] * step[1];
        if (!isfinite(step2)) return 1;
        const double largest = sqrt(step2);
        if (nu > 1e12 || largest <= k->stall_rad || (largest <= 1e-6 && ik_stationary(J, e, q, lo, hi, sqrt(err2))))
            return 1; /* the saddle probe and the unreachable verdict stay with the reference code */
        double q_new[2] = {q[0] + step[0], q[1] + step[1]}, foot_new[2], J_new[2][2], e_new[2];
        leg_fk(k, pitch, q_new, foot_new, J_new);
        e_new[0] = target[0] - foot_new[0];
        e_new[1] = target[1] - foot_new[1];
        const double err2_new = e_new[0] * e_new[0] + e_new[1] * e_new[1];
        if (!isfinite(err2_new)) return 1;
        const double actual = err2 - err2_new;
        if (actual <= 0.0) { nu *= 4.0; continue; }
        if (actual < 0.75 * err2) {
            const double r0 = e[0] - (J[0][0] * step[0] + J[0][1] * step[1]);
            const double r1 = e[1] - (J[1][0] * step[0] + J[1][1] * step[1]);
            const double predicted = err2 - (r0 * r0 + r1 * r1);
            if (predicted > 0.0) {
                const double ratio = actual / predicted;
                if (ratio < 0.25) nu *= 4.0;
                else if (ratio > 0.75) nu = 0.25 * nu > 1.0 ? 0.25 * nu : 1.0;
            }
        } else {
            nu = 0.25 * nu > 1.0 ? 0.25 * nu : 1.0;
        }
        q[0] = q_new[0];
        q[1] = q_new[1];
        memcpy(J, J_new, sizeof J);
        e[0] = e_new[0];
        e[1] = e_new[1];
        foot[0] = foot_new[0];
        foot[1] = foot_new[1];
        err2 = err2_new;
    }
    const double err = sqrt(err2);
    if (status != 0 && err <= k->reach_tolerance_m) status = 2;
    if (out) {
        out->status = status;
        out->iterations = iterations;
        out->error_m = err;
        out->foot[0] = foot[0];
        out->foot[1] = foot[1];
    }
    /* The walker uses the answer as it is; the caller keeps its clip to the box as the next warm start. */
    q_io[0] = q[0];
    q_io[1] = q[1];
    return 0;
}

/* ClosedFormLegIK.solve: crane_ik.analytic.TwoLinkLeg.inverse on the knee >= 0 branch, its wrap included. */
static void ik_closed_form(const FootholdParams *c, double pitch, const double *rel, double *q)
{
    const double lt = c->thigh_m, ls = c->shank_m;
    const double r = hypot(rel[0], rel[1]);
    double cos_k = (r * r - lt * lt - ls * ls) / (2.0 * lt * ls);
    cos_k = cos_k < -1.0 ? -1.0 : (cos_k > 1.0 ? 1.0 : cos_k);
    const double knee = acos(cos_k);
    const double phi = atan2(-rel[0], -rel[1]);
    const double thigh = phi - atan2(ls * sin(knee), lt + ls * cos(knee));
    double w = fmod(M_PI - thigh, 2.0 * M_PI); /* crane_ik.kernels.two_link.wrap_angle: into (-pi, pi] */
    if (w < 0.0) w += 2.0 * M_PI;
    q[0] = (M_PI - w) - pitch;
    q[1] = knee;
}

/* ContactTorqueFilter: 1 when the command breaks a row (then the filter's QP, in Python, decides). */
static int contact_filter_changes(const SimParams *p, const FootholdParams *c, const WalkerState *st, double *tau)
{
    double tau_p[NQ], ap[NQ], f[2], rate[NQ], acc[NQ];
    for (int j = 0; j < 4; ++j) {
        const double lim = p->torque_limit_nm[j];
        tau[j] = tau[j] < -lim ? -lim : (tau[j] > lim ? lim : tau[j]);
    }
    matvec(p->torque_map[st->stance], NQ, 4, tau, tau_p);
    crane_aba(st->qp, st->vp, tau_p, ap, f);
    const double mu = c->filter_mu, margin = 1e-7;
    if (!(f[1] >= c->filter_min_normal_force_n - 1e-9 + margin)) return 1;
    if (f[0] - mu * f[1] > 1e-9 - margin) return 1;
    if (-f[0] - mu * f[1] > 1e-9 - margin) return 1;
    matvec(p->relabel_inv[st->stance], NQ, NQ, st->vp, rate);
    matvec(p->relabel_inv[st->stance], NQ, NQ, ap, acc);
    for (int j = 0; j < 4; ++j) {
        const double v_max = c->filter_speed_fraction * p->speed_limit_radps[j];
        const double v_end = rate[1 + j] + p->control_dt_s * acc[1 + j];
        if (fabs(v_end) > v_max + 1e-12 - margin) return 1;
    }
    return 0;
}

static int foothold_controller(const SimParams *p, const void *params, const WalkerState *st, void *cstate,
                               double *tau, double *q_ref_log, double *phase)
{
    static const int legs[2][2] = {{0, 1}, {2, 3}};
    const FootholdParams *c = (const FootholdParams *)params;
    FootholdState *w = (FootholdState *)cstate;
    w->handover = 0;
    if (w->step_index < c->startup_steps) {
        timed_torque(p, &c->startup, st, tau, q_ref_log);
        *phase = NAN;
    } else {
        if (c->residual.on && c->residual.external && residual_decision_due(&c->residual, w, st->stance)) {
            w->handover = 3;
            return 1;
        }
        double joints[NQ], rates[NQ], q_ref[4], v_ref[4];
        matvec(p->relabel_inv[st->stance], NQ, NQ, st->qp, joints);
        matvec(p->relabel_inv[st->stance], NQ, NQ, st->vp, rates);
        const double pitch = joints[0], pitch_rate = rates[0];
        const int hip_s = legs[st->stance][0], knee_s = legs[st->stance][1];
        const int hip_w = legs[1 - st->stance][0], knee_w = legs[1 - st->stance][1];
        /* hip_from_pinned */
        const double a = st->qp[0], ab = st->qp[0] + st->qp[1], da = st->vp[0], dab = st->vp[0] + st->vp[1];
        const double ls = c->startup.shank_m, lt = c->startup.thigh_m;
        const double hx = ls * sin(a) + lt * sin(ab) + st->stance_foot_xz[0];
        const double hz = ls * cos(a) + lt * cos(ab) + st->stance_foot_xz[1];
        const double vx_m = ls * cos(a) * da + lt * cos(ab) * dab;
        const double vz_m = -ls * sin(a) * da - lt * sin(ab) * dab;
        double vx, vz;
        if (c->feedforward_filter_s == 0.0 || !w->has_lp) {
            vx = vx_m;
            vz = vz_m;
        } else {
            double alpha = p->control_dt_s / c->feedforward_filter_s;
            if (alpha > 1.0) alpha = 1.0;
            vx = w->lp_x + alpha * (vx_m - w->lp_x);
            vz = w->lp_z + alpha * (vz_m - w->lp_z);
        }
        w->has_lp = 1;
        w->lp_x = vx;
        w->lp_z = vz;
        const double s = (hx - w->hip_x0) / w->hip_travel, s_dot = vx / w->hip_travel;
        const double t_in = st->t_s - st->step_start_s;
        double timed = t_in / c->lift_time_s;
        timed = c->lift_phase * (timed < 1.0 ? timed : 1.0);
        const double s_z = s > timed ? s : timed;
        double x, z, dx, dz;
        swing_point(c, w, s, s_z, &x, &z, &dx, &dz);
        const double foot_vx = dx * s_dot;
        double foot_vz;
        if (s_z > s) foot_vz = dz * (t_in < c->lift_time_s ? c->lift_phase / c->lift_time_s : 0.0);
        else foot_vz = dz * s_dot;
        double rel[2] = {x - hx, z - hz};
        const double reach = c->max_reach_fraction * (lt + ls);
        const double dist = hypot(rel[0], rel[1]);
        if (dist > reach) {
            rel[0] = rel[0] * reach / dist;
            rel[1] = rel[1] * reach / dist;
        }
        double leg_q[2];
        if (c->ik_closed_form) {
            ik_closed_form(c, pitch, rel, leg_q);
        } else {
            leg_q[0] = w->ik_q[0];
            leg_q[1] = w->ik_q[1];
            const int leg = 1 - st->stance;
            IkOutcome outcome;
            if (ik_solve(&c->ik[leg], pitch, rel, leg_q, &outcome)) { w->handover = 1; return 1; }
            w->ik_outcomes[outcome.status] += 1;
            for (int j = 0; j < 2; ++j) {
                const double lo = c->ik[leg].lower[j], hi = c->ik[leg].upper[j];
                w->ik_q[j] = leg_q[j] < lo ? lo : (leg_q[j] > hi ? hi : leg_q[j]);
            }
        }
        const double hip_rel = leg_q[0], knee = leg_q[1];
        const double phi = hip_rel + pitch;
        const double c1 = cos(phi), s1 = sin(phi), c12 = cos(phi + knee), s12 = sin(phi + knee);
        const double j11 = -lt * c1 - ls * c12, j12 = -ls * c12;
        const double j21 = lt * s1 + ls * s12, j22 = ls * s12;
        const double ex = foot_vx - vx, ez = foot_vz - vz;
        const double lam = c->jacobian_damping;
        const double a11 = j11 * j11 + j21 * j21 + lam, a12 = j11 * j12 + j21 * j22, a22 = j12 * j12 + j22 * j22 + lam;
        const double b1 = j11 * ex + j21 * ez, b2 = j12 * ex + j22 * ez;
        const double det = a11 * a22 - a12 * a12;
        const double dphi = (a22 * b1 - a12 * b2) / det, dknee = (a11 * b2 - a12 * b1) / det;
        q_ref[hip_s] = joints[1 + hip_s] + (pitch - w->lean_rad);
        v_ref[hip_s] = rates[1 + hip_s] + pitch_rate;
        const double end = c->step_down_knee_end_phase, extra = w->knee_extra;
        double knee_bend, knee_rate;
        if (s < end || c->step_down_knee_release == 0.0) {
            double blend = s / end;
            blend = blend < 0.0 ? 0.0 : (blend > 1.0 ? 1.0 : blend);
            knee_bend = extra * blend * blend * (3.0 - 2.0 * blend);
            knee_rate = (0.0 < s && s < end) ? extra * 6.0 * blend * (1.0 - blend) * s_dot / end : 0.0;
        } else {
            const double span = 1.0 - end > 1e-9 ? 1.0 - end : 1e-9;
            double blend = (s - end) / span;
            if (blend > 1.0) blend = 1.0;
            const double drop = extra * c->step_down_knee_release;
            knee_bend = extra - drop * blend * blend * (3.0 - 2.0 * blend);
            knee_rate = s < 1.0 ? -drop * 6.0 * blend * (1.0 - blend) * s_dot / span : 0.0;
        }
        q_ref[knee_s] = c->stance_knee_rad + knee_bend;
        v_ref[knee_s] = knee_rate;
        q_ref[hip_w] = hip_rel;
        v_ref[hip_w] = dphi - pitch_rate;
        q_ref[knee_w] = knee;
        v_ref[knee_w] = dknee;
        /* FootholdGait._transition */
        const double duration = c->transition_time_s;
        if (duration > 0.0) {
            if (!w->has_offset) {
                for (int j = 0; j < 4; ++j) {
                    w->delta[j] = joints[1 + j] - q_ref[j];
                    w->eps[j] = rates[1 + j] - v_ref[j];
                }
                w->has_offset = 1;
            }
            const double u = t_in / duration;
            if (u < 1.0) {
                const double u2 = u * u, u3 = u * u * u;
                const double h00 = 2.0 * u3 - 3.0 * u2 + 1.0, h10 = (u3 - 2.0 * u2 + u) * duration;
                const double d00 = (6.0 * u2 - 6.0 * u) / duration, d10 = 3.0 * u2 - 4.0 * u + 1.0;
                for (int j = 0; j < 4; ++j) {
                    q_ref[j] = q_ref[j] + h00 * w->delta[j] + h10 * w->eps[j];
                    v_ref[j] = v_ref[j] + d00 * w->delta[j] + d10 * w->eps[j];
                }
            }
        }
        if (c->correction.on) {
            double command[4];
            correct_swing_leg(&c->correction, joints, hip_w, knee_w, q_ref, command, w->last_increment);
            joint_torque(&c->stance_ctrl[st->stance], joints + 1, rates + 1, command, v_ref, tau);
        } else if (c->residual.on) {
            double command[4];
            const double hvx = ls * cos(a) * da + lt * cos(a + st->qp[1]) * (da + st->vp[1]);
            residual_swing_leg(&c->residual, w, st, joints, rates, v_ref, s, hvx, hip_w, knee_w, q_ref, command);
            joint_torque(&c->stance_ctrl[st->stance], joints + 1, rates + 1, command, v_ref, tau);
        } else {
            joint_torque(&c->stance_ctrl[st->stance], joints + 1, rates + 1, q_ref, v_ref, tau);
        }
        if (c->gravity_compensation) add_gravity_compensation(p, st, tau);
        memcpy(q_ref_log, q_ref, sizeof q_ref);
        *phase = s;
    }
    if (c->filter_on && contact_filter_changes(p, c, st, tau)) { w->handover = 2; return 1; }
    return 0;
}

int crane_foothold_ticks(const SimParams *p, const TerrainTable *terrain, const FootholdParams *c, FootholdState *w,
                         WalkerState *st, int max_ticks, double *rec_t, double *rec_qp, double *rec_vp,
                         double *rec_tau, double *rec_force, double *rec_qref, double *rec_phase)
{
    return run_ticks(p, terrain, foothold_controller, c, w, (int)sizeof *w, st, max_ticks, rec_t, rec_qp, rec_vp,
                     rec_tau, rec_force, rec_qref, rec_phase);
}

/* Entry points of the pieces above, for the tests (each against its Python or library counterpart). */
void crane_box_qp2(const double *H, const double *f, const double *lo, const double *hi, double *x)
{
    const double Hm[2][2] = {{H[0], H[1]}, {H[2], H[3]}};
    box_qp2(Hm, f, lo, hi, x);
}

int crane_leg_ik(const LegIk *k, double pitch, const double *target, double *q_io, IkOutcome *out)
{
    return ik_solve(k, pitch, target, q_io, out);
}

void crane_leg_fk(const LegIk *k, double pitch, const double *q, double *p, double *J)
{
    double Jm[2][2];
    leg_fk(k, pitch, q, p, Jm);
    J[0] = Jm[0][0];
    J[1] = Jm[0][1];
    J[2] = Jm[1][0];
    J[3] = Jm[1][1];
}

void crane_swing_point(const FootholdParams *c, const FootholdState *w, double s, double s_z, double *out)
{
    swing_point(c, w, s, s_z, out, out + 1, out + 2, out + 3);
}

void crane_joint_torque(const JointCtrl *c, const double *q, const double *v, const double *q_ref,
                        const double *v_ref, double *tau)
{
    joint_torque(c, q, v, q_ref, v_ref, tau);
}

/* Sizes of the structures shared with Python (crane_dynamics/fast/kernel.py checks them at load): writes
 * at most n of them into out and returns how many there are. */
int crane_struct_sizes(long *out, int n)
{
    const long sizes[] = {
        (long)sizeof(SimParams),      (long)sizeof(TerrainTable), (long)sizeof(JointCtrl),
        (long)sizeof(TimedGaitParams), (long)sizeof(WalkerState), (long)sizeof(FootholdParams),
        (long)sizeof(FootholdState),  (long)sizeof(LegIk),        (long)sizeof(IkOutcome),
        (long)sizeof(Residual),
    };
    const int count = (int)(sizeof sizes / sizeof sizes[0]);
    for (int i = 0; i < n && i < count; ++i) out[i] = sizes[i];
    return count;
}

/* The layout of the structures shared with Python, field by field: every field of SimParams, TerrainTable,
 * JointCtrl, TimedGaitParams, WalkerState, Mlp, Correction, Residual, LegIk, IkOutcome, FootholdParams and
 * FootholdState with its offset and size in bytes. crane_dynamics/fast/kernel.py compares each ctypes
 * field's offset and size with these at load (a structure of the right size with two fields swapped would
 * pass a size check). A field added to a structure is added here too (a field missing here, or here and not
 * in Python, is refused at load). */
typedef struct {
    const char *structure, *field;
    long offset, size;
} FieldLayout;

#define FIELD(S, f) {#S, #f, (long)offsetof(S, f), (long)sizeof(((S *)0)->f)}
static const FieldLayout field_layout[] = {
    FIELD(SimParams, control_dt_s), FIELD(SimParams, substep_s), FIELD(SimParams, substeps),
    FIELD(SimParams, integrator), FIELD(SimParams, max_time_s), FIELD(SimParams, arm_height_m),
    FIELD(SimParams, min_hip_height_m), FIELD(SimParams, max_pitch_rad), FIELD(SimParams, miss_depth_m),
    FIELD(SimParams, scuff_depth_m), FIELD(SimParams, friction_mu), FIELD(SimParams, min_normal_force_n),
    FIELD(SimParams, enforce_torque_limits), FIELD(SimParams, stop_on_physics),
    FIELD(SimParams, torque_limit_nm), FIELD(SimParams, speed_limit_radps),
    FIELD(SimParams, lowest_support_m), FIELD(SimParams, force_margin_n), FIELD(SimParams, length_margin_m),
    FIELD(SimParams, angle_margin_rad), FIELD(SimParams, speed_margin_radps), FIELD(SimParams, relabel_inv),
    FIELD(SimParams, torque_map), FIELD(SimParams, joint_from_pinned), FIELD(SimParams, swing_foot_frame),
    FIELD(SimParams, stance_knee_frame), FIELD(SimParams, hip_frame), FIELD(SimParams, swing_knee_frame),
    FIELD(TerrainTable, breaks_m), FIELD(TerrainTable, heights_m), FIELD(TerrainTable, n_breaks),
    FIELD(JointCtrl, kind), FIELD(JointCtrl, kp), FIELD(JointCtrl, kd), FIELD(JointCtrl, limit_nm),
    FIELD(JointCtrl, scale_e), FIELD(JointCtrl, scale_de), FIELD(JointCtrl, slope_e),
    FIELD(JointCtrl, slope_de), FIELD(JointCtrl, coef),
    FIELD(TimedGaitParams, step_time_s), FIELD(TimedGaitParams, torso_lean_rad),
    FIELD(TimedGaitParams, stance_knee_rad), FIELD(TimedGaitParams, step_angle_rad),
    FIELD(TimedGaitParams, swing_knee_peak_rad), FIELD(TimedGaitParams, swing_knee_end_rad),
    FIELD(TimedGaitParams, target_speed_mps), FIELD(TimedGaitParams, speed_gain_rad_per_mps),
    FIELD(TimedGaitParams, gravity_compensation), FIELD(TimedGaitParams, ctrl),
    FIELD(TimedGaitParams, shank_m), FIELD(TimedGaitParams, thigh_m),
    FIELD(WalkerState, qp), FIELD(WalkerState, vp), FIELD(WalkerState, t_s), FIELD(WalkerState, step_start_s),
    FIELD(WalkerState, stance_foot_xz), FIELD(WalkerState, swing_thigh_start_rad),
    FIELD(WalkerState, swing_knee_start_rad), FIELD(WalkerState, stance), FIELD(WalkerState, armed),
    FIELD(WalkerState, stop),
    FIELD(Mlp, n_inputs), FIELD(Mlp, n_layers), FIELD(Mlp, rows), FIELD(Mlp, cols), FIELD(Mlp, weight),
    FIELD(Mlp, bias), FIELD(Mlp, obs_scale), FIELD(Mlp, dq_max),
    FIELD(Correction, on), FIELD(Correction, net), FIELD(Correction, lower_rad), FIELD(Correction, upper_rad),
    FIELD(Residual, on), FIELD(Residual, decision_period_ticks), FIELD(Residual, external),
    FIELD(Residual, net), FIELD(Residual, lower_rad), FIELD(Residual, upper_rad), FIELD(Residual, dq_max),
    FIELD(Residual, obs_scale), FIELD(Residual, max_phase),
    FIELD(LegIk, thigh_m), FIELD(LegIk, shank_m), FIELD(LegIk, max_iterations), FIELD(LegIk, damping),
    FIELD(LegIk, lm_damping), FIELD(LegIk, tolerance_m), FIELD(LegIk, stall_rad),
    FIELD(LegIk, reach_tolerance_m), FIELD(LegIk, lower), FIELD(LegIk, upper),
    FIELD(IkOutcome, status), FIELD(IkOutcome, iterations), FIELD(IkOutcome, error_m), FIELD(IkOutcome, foot),
    FIELD(FootholdParams, startup), FIELD(FootholdParams, stance_ctrl), FIELD(FootholdParams, startup_steps),
    FIELD(FootholdParams, xfrac), FIELD(FootholdParams, apex_phase),
    FIELD(FootholdParams, descent_m_per_phase), FIELD(FootholdParams, smooth_swing),
    FIELD(FootholdParams, lift_phase), FIELD(FootholdParams, lift_time_s),
    FIELD(FootholdParams, max_reach_fraction), FIELD(FootholdParams, jacobian_damping),
    FIELD(FootholdParams, stance_knee_rad), FIELD(FootholdParams, step_down_knee_end_phase),
    FIELD(FootholdParams, step_down_knee_release), FIELD(FootholdParams, transition_time_s),
    FIELD(FootholdParams, feedforward_filter_s), FIELD(FootholdParams, gravity_compensation),
    FIELD(FootholdParams, thigh_m), FIELD(FootholdParams, shank_m), FIELD(FootholdParams, ik_closed_form),
    FIELD(FootholdParams, ik), FIELD(FootholdParams, filter_on),
    FIELD(FootholdParams, filter_min_normal_force_n), FIELD(FootholdParams, filter_mu),
    FIELD(FootholdParams, filter_speed_fraction), FIELD(FootholdParams, correction),
    FIELD(FootholdParams, residual),
    FIELD(FootholdState, step_index), FIELD(FootholdState, start_x), FIELD(FootholdState, start_z),
    FIELD(FootholdState, target_x), FIELD(FootholdState, target_z), FIELD(FootholdState, apex_z),
    FIELD(FootholdState, hip_x0), FIELD(FootholdState, hip_travel), FIELD(FootholdState, lean_rad),
    FIELD(FootholdState, knee_extra), FIELD(FootholdState, has_lp), FIELD(FootholdState, lp_x),
    FIELD(FootholdState, lp_z), FIELD(FootholdState, has_offset), FIELD(FootholdState, delta),
    FIELD(FootholdState, eps), FIELD(FootholdState, ik_q), FIELD(FootholdState, last_increment),
    FIELD(FootholdState, residual_ticks), FIELD(FootholdState, residual_stance),
    FIELD(FootholdState, raw_increment), FIELD(FootholdState, desired_speed_mps),
    FIELD(FootholdState, ik_outcomes), FIELD(FootholdState, handover),
};
#undef FIELD

/* Writes at most n entries of the table (structure and field names, offsets, sizes; any output may be
 * NULL when n is 0) and returns how many there are. */
int crane_struct_layout(const char **structures, const char **fields, long *offsets, long *sizes, int n)
{
    const int count = (int)(sizeof field_layout / sizeof field_layout[0]);
    for (int i = 0; i < n && i < count; ++i) {
        structures[i] = field_layout[i].structure;
        fields[i] = field_layout[i].field;
        offsets[i] = field_layout[i].offset;
        sizes[i] = field_layout[i].size;
    }
    return count;
}

void crane_correct_swing_leg(const Correction *c, const double *joints, int hip_w, int knee_w, const double *q_ref,
                             double *command, double *increment)
{
    correct_swing_leg(c, joints, hip_w, knee_w, q_ref, command, increment);
}
