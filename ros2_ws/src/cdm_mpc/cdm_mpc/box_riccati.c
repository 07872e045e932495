/*
 * Box-constrained Riccati recursion for the MPC's LQ subproblem (see box_riccati.py).
 *
 *   min  sum_k 1/2 x'Q x + 1/2 u'R u + x'S u + q'x + r'u  +  1/2 x_N'Q_N x_N + q_N'x_N
 *   s.t. x_{k+1} = A_k x_k + B_k u_k + d_k,  x_0 given,  lb_k <= u_k <= ub_k
 *
 * Box-DDP on an LQ problem (Tassa, Mansard, Todorov, ICRA 2014): a backward Riccati pass
 * whose per-knot control step is a box QP solved by projected Newton (the gains act on
 * the free inputs only), then a forward pass through the linear dynamics with clamping
 * and a line search on the exact quadratic cost; repeated until the expected decrease is
 * below tol. Without active bounds one pass is the exact LQR solution.
 *
 * Sparsity: E_k = A_k - I and B_k are scanned for nonzeros per knot, and every product
 * with them (A'PA = P + PE + (PE)' + E'PE, B'PB, B'PA) costs O(nx * nnz) instead of
 * O(nx^3). Inputs pinned by lb == ub are clamped from the start, so the dense work
 * (Cholesky, gains, P update) is over the free inputs only.
 *
 * Row-major arrays, except that with col_major != 0 the per-knot blocks A_k, B_k and S_k are
 * column-major (as CasADi's mapped functions return them, so the caller copies nothing); Q_k
 * and R_k are symmetric either way. The caller provides the workspace
 * (box_riccati_work_size). Returns 0 on success, -1 if the regularisation failed.
 */
#include <math.h>
#include <string.h>

typedef struct {
  int n;
  int *i, *j;
  double *v;
} Nonzeros;

/* Element (a, b) of a rows x cols block, row- or column-major. */
#define AT(M, a, b, rows, cols, col_major) ((col_major) ? (M)[(b) * (rows) + (a)] : (M)[(a) * (cols) + (b)])

static void scan(Nonzeros *nz, const double *M, int rows, int cols, int minus_identity, int col_major) {
  nz->n = 0;
  for (int a = 0; a < rows; ++a)
    for (int b = 0; b < cols; ++b) {
      double v = AT(M, a, b, rows, cols, col_major) - ((minus_identity && a == b) ? 1.0 : 0.0);
      if (v != 0.0) {
        nz->i[nz->n] = a;
        nz->j[nz->n] = b;
        nz->v[nz->n] = v;
        nz->n++;
      }
    }
}

/* In-place Cholesky of the n x n (row-major, stride ld) matrix; lower triangle. 0 if PD. */
static int cholesky(double *M, int n, int ld) {
  for (int j = 0; j < n; ++j) {
    double s = M[j * ld + j];
    for (int k = 0; k < j; ++k) s -= M[j * ld + k] * M[j * ld + k];
    if (!(s > 0.0)) return -1;
    double d = sqrt(s);
    M[j * ld + j] = d;
    for (int i = j + 1; i < n; ++i) {
      double t = M[i * ld + j];
      for (int k = 0; k < j; ++k) t -= M[i * ld + k] * M[j * ld + k];
      M[i * ld + j] = t / d;
    }
  }
  return 0;
}

/* Solve (L L') x = b in place (b of length n). */
static void chol_solve(const double *L, int n, int ld, double *b) {
  for (int i = 0; i < n; ++i) {
    double t = b[i];
    for (int k = 0; k < i; ++k) t -= L[i * ld + k] * b[k];
    b[i] = t / L[i * ld + i];
  }
  for (int i = n - 1; i >= 0; --i) {
    double t = b[i];
    for (int k = i + 1; k < n; ++k) t -= L[k * ld + i] * b[k];
    b[i] = t / L[i * ld + i];
  }
}

static double clampd(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

static double qp_value(const double *H, const double *g, const double *x, int n) {
  double f = 0.0;
  for (int a = 0; a < n; ++a) {
    double t = 0.5 * H[a * n + a] * x[a];
    for (int b = a + 1; b < n; ++b) t += H[a * n + b] * x[b];
    f += x[a] * (t + g[a]);
  }
  return f;
}

/*
 * Projected-Newton box QP: min 1/2 x'Hx + g'x, lo <= x <= hi, warm-started from x.
 * On return: free[] marks the free inputs, Lf holds the Cholesky factor of H_FF
 * (nf x nf, stride nf) and nf their count. Returns 0, or -1 if H_FF is not PD.
 */
static int box_qp(const double *H, const double *g, const double *lo, const double *hi, int n, double *x,
                  int *free_idx, int *nf_out, double *Lf, double *grad, double *step, double *trial) {
  int nf = -1;
  for (int a = 0; a < n; ++a) x[a] = clampd(x[a], lo[a], hi[a]);
  for (int it = 0; it < 100; ++it) {
    for (int a = 0; a < n; ++a) {
      double t = g[a];
      for (int b = 0; b < n; ++b) t += H[a * n + b] * x[b];
      grad[a] = t;
    }
    int m = 0, changed = 0;
    for (int a = 0; a < n; ++a) {
      int clamped = (lo[a] == hi[a]) || (x[a] <= lo[a] && grad[a] > 0.0) || (x[a] >= hi[a] && grad[a] < 0.0);
      if (!clamped) {
        if (nf < 0 || m >= nf || free_idx[m] != a) changed = 1;
        free_idx[m++] = a;
      }
    }
    if (m != nf) changed = 1;
    nf = m;
    if (nf == 0) break;
    if (changed) {
      for (int a = 0; a < nf; ++a)
        for (int b = 0; b < nf; ++b) Lf[a * nf + b] = H[free_idx[a] * n + free_idx[b]];
      if (cholesky(Lf, nf, nf) != 0) return -1;
    }
    double gnorm = 0.0;
    for (int a = 0; a < nf; ++a) {
      step[a] = -grad[free_idx[a]];
      gnorm += grad[free_idx[a]] * grad[free_idx[a]];
    }
    if (gnorm < 1e-24) break;
    chol_solve(Lf, nf, nf, step);
    double sdotg = 0.0;
    for (int a = 0; a < nf; ++a) sdotg += step[a] * grad[free_idx[a]];
    double f0 = qp_value(H, g, x, n), alpha = 1.0, f = f0;
    int accepted = 0;
    while (alpha > 1e-10) {
      memcpy(trial, x, sizeof(double) * n);
      for (int a = 0; a < nf; ++a) {
        int i = free_idx[a];
        trial[i] = clampd(x[i] + alpha * step[a], lo[i], hi[i]);
      }
      f = qp_value(H, g, trial, n);
      if (f - f0 <= 0.1 * alpha * sdotg) {
        accepted = 1;
        break;
      }
      alpha *= 0.5;
    }
    if (!accepted) break;
    memcpy(x, trial, sizeof(double) * n);
    if (f0 - f <= 1e-15 * (1.0 + fabs(f))) break;
  }
  /* The free set and factor at the final point (what the feedback gains use); the factor of
   * the last iteration is kept when the free set did not change. */
  for (int a = 0; a < n; ++a) {
    double t = g[a];
    for (int b = 0; b < n; ++b) t += H[a * n + b] * x[b];
    grad[a] = t;
  }
  int factored = nf, same = nf > 0;
  nf = 0;
  for (int a = 0; a < n; ++a) {
    int clamped = (lo[a] == hi[a]) || (x[a] <= lo[a] && grad[a] > 0.0) || (x[a] >= hi[a] && grad[a] < 0.0);
    if (!clamped) {
      if (nf >= factored || free_idx[nf] != a) same = 0;
      free_idx[nf++] = a;
    }
  }
  if (nf != factored) same = 0;
  if (!same) {
    for (int a = 0; a < nf; ++a)
      for (int b = 0; b < nf; ++b) Lf[a * nf + b] = H[free_idx[a] * n + free_idx[b]];
    if (nf > 0 && cholesky(Lf, nf, nf) != 0) return -1;
  }
  *nf_out = nf;
  return 0;
}

static double total_cost(int N, int nx, int nu, const double *Q, const double *R, const double *S, const double *q,
                         const double *r, const double *QN, const double *qN, const double *X, const double *U,
                         int col_major) {
  double J = 0.0;
  for (int k = 0; k < N; ++k) {
    const double *x = X + k * nx, *u = U + k * nu;
    J += qp_value(Q + k * nx * nx, q + k * nx, x, nx) + qp_value(R + k * nu * nu, r + k * nu, u, nu);
    const double *Sk = S + k * nx * nu;
    for (int a = 0; a < nx; ++a) {
      double t = 0.0;
      for (int b = 0; b < nu; ++b) t += AT(Sk, a, b, nx, nu, col_major) * u[b];
      J += x[a] * t;
    }
  }
  return J + qp_value(QN, qN, X + N * nx, nx);
}

/* x_next = x + E x + B_act u_act + d_pinned, with E = A - I and B_act (the active inputs' columns,
 * numbered through act) given by their nonzeros, and d_pinned = d + B_pinned u_pinned. */
static void rollout_step(int nx, const Nonzeros *E, const Nonzeros *B, const int *act, const double *d_pinned,
                         const double *x, const double *u, double *x_next) {
  for (int a = 0; a < nx; ++a) x_next[a] = x[a] + d_pinned[a];
  for (int e = 0; e < E->n; ++e) x_next[E->i[e]] += E->v[e] * x[E->j[e]];
  for (int e = 0; e < B->n; ++e) x_next[B->i[e]] += B->v[e] * u[act[B->j[e]]];
}

/* Workspace sizes (doubles, ints) of box_riccati for these dimensions. */
void box_riccati_work_size(int N, int nx, int nu, long *n_double, long *n_int) {
  long nxx = (long)nx * nx, nxu = (long)nx * nu, nuu = (long)nu * nu;
  *n_double = 3 * nxx + 3 * nxu + nuu + 3 * nx + 7 * nu + (long)N * (nxu + nu) + (long)(N + 1) * nx +
              (long)N * nu + (long)N * (nxx + nxu) + (long)N * (nuu + nxu + nu) + (long)N * nx + 2L * N * nxx;
  *n_int = nu + 2L * N * (nxx + nxu) + 2L * N + (long)N * nu + (long)N * nu + N + nu + N;
}

static double *take(double **w, long n) {
  double *p = *w;
  *w += n;
  return p;
}

static int *take_int(int **w, long n) {
  int *p = *w;
  *w += n;
  return p;
}

/*
 * X: (N+1) x nx out; U: N x nu, in (initial guess, clipped) and out; work/iwork: the sizes of
 * box_riccati_work_size.
 * info: [0] iterations, [1] final cost, [2] 1 if converged, [3] regularisation used,
 *       [4] last step length.
 */
int box_riccati(int N, int nx, int nu, const double *A, const double *B, const double *Q, const double *R,
                const double *S, const double *q, const double *r, const double *d, const double *QN,
                const double *qN, const double *x0, const double *lb, const double *ub, int col_major, int max_iter,
                double tol, double *X, double *U, double *info, double *work, int *iwork) {
  int status = 0;
  long nxx = (long)nx * nx, nxu = (long)nx * nu, nuu = (long)nu * nu;
  double *w = work;
  int *iw = iwork;
  double *P = take(&w, nxx), *PE = take(&w, nxx), *PA = take(&w, nxx);
  double *PB = take(&w, nxu), *KF = take(&w, nxu), *QuxF = take(&w, nxu);
  double *Lf = take(&w, nuu);
  double *p = take(&w, nx), *Qx = take(&w, nx), *dx = take(&w, nx);
  double *Qu = take(&w, nu), *grad = take(&w, nu), *step = take(&w, nu), *trial = take(&w, nu);
  double *lo = take(&w, nu), *hi = take(&w, nu), *kk = take(&w, nu);
  double *Kall = take(&w, (long)N * nxu), *kall = take(&w, (long)N * nu);
  double *Xn = take(&w, (long)(N + 1) * nx), *Un = take(&w, (long)N * nu);
  double *nz_v = take(&w, (long)N * (nxx + nxu));
  double *d_pinned = take(&w, (long)N * nx);
  double *Quu_all = take(&w, (long)N * nuu), *Qux_all = take(&w, (long)N * nxu), *Qu_all = take(&w, (long)N * nu);
  double *Qxx_all = take(&w, (long)N * nxx), *P_all = take(&w, (long)N * nxx);
  int *free_idx = take_int(&iw, nu);
  int *nz_i = take_int(&iw, (long)N * (nxx + nxu)), *nz_j = take_int(&iw, (long)N * (nxx + nxu));
  int *counts = take_int(&iw, 2L * N), *is_free = take_int(&iw, (long)N * nu);
  int *active = take_int(&iw, (long)N * nu), *n_active = take_int(&iw, N), *compact = take_int(&iw, nu);
  int *nf_all = take_int(&iw, N);
  memset(kall, 0, sizeof(double) * (size_t)N * nu);
  /* The nonzeros of every knot's E = A - I and B, scanned once per call. */
#define KNOT_E(k) ((Nonzeros){counts[2 * (k)], nz_i + (k) * (nxx + nxu), nz_j + (k) * (nxx + nxu), nz_v + (k) * (nxx + nxu)})
#define KNOT_B(k)                                                                                          \
  ((Nonzeros){counts[2 * (k) + 1], nz_i + (k) * (nxx + nxu) + nxx, nz_j + (k) * (nxx + nxu) + nxx,        \
              nz_v + (k) * (nxx + nxu) + nxx})
  for (int k = 0; k < N; ++k) {
    Nonzeros e = KNOT_E(k), b = KNOT_B(k);
    scan(&e, A + k * nxx, nx, nx, 1, col_major);
    scan(&b, B + k * nxu, nx, nu, 0, col_major);
    /* Active inputs (lb < ub); B's nonzeros of pinned inputs dropped, the others renumbered. */
    int *act = active + k * nu, *position = compact, na = 0;
    for (int a = 0; a < nu; ++a) {
      position[a] = lb[k * nu + a] < ub[k * nu + a] ? na : -1;
      if (position[a] >= 0) act[na++] = a;
    }
    n_active[k] = na;
    int kept = 0;
    double *dp = d_pinned + k * nx;
    memcpy(dp, d + k * nx, sizeof(double) * nx);
    for (int m = 0; m < b.n; ++m) {
      if (position[b.j[m]] < 0) dp[b.i[m]] += b.v[m] * lb[k * nu + b.j[m]];
    }
    for (int m = 0; m < b.n; ++m)
      if (position[b.j[m]] >= 0) {
        b.i[kept] = b.i[m];
        b.j[kept] = position[b.j[m]];
        b.v[kept] = b.v[m];
        kept++;
      }
    counts[2 * k] = e.n;
    counts[2 * k + 1] = kept;
  }

  /* Nominal: the clipped guess rolled out from x0. */
  memcpy(X, x0, sizeof(double) * nx);
  for (int k = 0; k < N; ++k) {
    for (int a = 0; a < nu; ++a) U[k * nu + a] = clampd(U[k * nu + a], lb[k * nu + a], ub[k * nu + a]);
    {
      Nonzeros e = KNOT_E(k), b = KNOT_B(k);
      rollout_step(nx, &e, &b, active + k * nu, d_pinned + k * nx, X + k * nx, U + k * nu, X + (k + 1) * nx);
    }
  }
  double J = total_cost(N, nx, nu, Q, R, S, q, r, QN, qN, X, U, col_major);
  double mu = 0.0, alpha = 0.0, mu_stored = -1.0;
  int iter = 0, converged = 0;
  while (iter < max_iter) {
    ++iter;
    /* ---- backward pass ---- */
    double dV1 = 0.0, dV2 = 0.0;
    int failed = 0;
    /* The quadratic terms (Qxx, Quu, Qux, the gains, P) of knot k depend on the data and on
     * the free sets of knots k..N-1 only, not on the nominal: a pass after the first keeps
     * those of the previous pass from the end of the horizon down to the first knot whose
     * free set changed. */
    int reuse = mu_stored == mu;
    mu_stored = -1.0; /* valid again only once this pass completes */
    memcpy(P, QN, sizeof(double) * nxx);
    for (int a = 0; a < nx; ++a) {
      double t = qN[a];
      for (int b = 0; b < nx; ++b) t += QN[a * nx + b] * X[N * nx + b];
      p[a] = t;
    }
    for (int k = N - 1; k >= 0 && !failed; --k) {
      const double *Qk = Q + k * nxx, *Rk = R + k * nuu;
      const double *Sk = S + k * nxu, *x = X + k * nx, *u = U + k * nu;
      const Nonzeros Ek = KNOT_E(k), Bk = KNOT_B(k); /* Bk.j: compact (active) input index */
      const int *act = active + k * nu, na = n_active[k];
      /* Gradients of the stage cost at the nominal, plus the value gradient through the dynamics. */
      for (int a = 0; a < nx; ++a) {
        double t = q[k * nx + a] + p[a];
        for (int b = 0; b < nx; ++b) t += Qk[a * nx + b] * x[b];
        for (int b = 0; b < nu; ++b) t += AT(Sk, a, b, nx, nu, col_major) * u[b];
        Qx[a] = t;
      }
      for (int e = 0; e < Ek.n; ++e) Qx[Ek.j[e]] += Ek.v[e] * p[Ek.i[e]];
      for (int ia = 0; ia < na; ++ia) {
        int a = act[ia];
        double t = r[k * nu + a];
        for (int b = 0; b < nu; ++b) t += Rk[a * nu + b] * u[b];
        for (int b = 0; b < nx; ++b) t += AT(Sk, b, a, nx, nu, col_major) * x[b];
        Qu[ia] = t;
      }
      for (int e = 0; e < Bk.n; ++e) Qu[Bk.j[e]] += Bk.v[e] * p[Bk.i[e]];
      double *Qxx_k = Qxx_all + k * nxx, *Quu_k = Quu_all + k * nuu, *Qux_k = Qux_all + k * nxu;
      if (!reuse) {
        /* PE = P E; PA = P + PE; Qxx = Q + A'PA = Q + PA + E'PA. */
        memset(PE, 0, sizeof(double) * nxx);
        for (int e = 0; e < Ek.n; ++e) {
          int i = Ek.i[e], j = Ek.j[e];
          double v = Ek.v[e];
          for (int a = 0; a < nx; ++a) PE[a * nx + j] += P[a * nx + i] * v;
        }
        for (long s = 0; s < nxx; ++s) PA[s] = P[s] + PE[s];
        for (long s = 0; s < nxx; ++s) Qxx_k[s] = Qk[s] + PA[s];
        for (int e = 0; e < Ek.n; ++e) {
          int i = Ek.i[e], j = Ek.j[e];
          double v = Ek.v[e];
          for (int b = 0; b < nx; ++b) Qxx_k[j * nx + b] += v * PA[i * nx + b];
        }
        /* Over the active (not pinned) inputs only: PB = P B; Quu = R + B'PB (+ mu I); Qux = S' + B'PA. */
        memset(PB, 0, sizeof(double) * (size_t)nx * na);
        for (int e = 0; e < Bk.n; ++e) {
          int i = Bk.i[e], j = Bk.j[e];
          double v = Bk.v[e];
          for (int a = 0; a < nx; ++a) PB[a * na + j] += P[a * nx + i] * v;
        }
        for (int ia = 0; ia < na; ++ia) {
          for (int ib = 0; ib < na; ++ib) Quu_k[ia * na + ib] = Rk[act[ia] * nu + act[ib]];
          Quu_k[ia * na + ia] += mu;
          for (int b = 0; b < nx; ++b) Qux_k[ia * nx + b] = AT(Sk, b, act[ia], nx, nu, col_major);
        }
        for (int e = 0; e < Bk.n; ++e) {
          int i = Bk.i[e], j = Bk.j[e];
          double v = Bk.v[e];
          for (int b = 0; b < na; ++b) Quu_k[j * na + b] += v * PB[i * na + b];
          for (int b = 0; b < nx; ++b) Qux_k[j * nx + b] += v * PA[i * nx + b];
        }
      }
      /* Control step: the box QP over the bounds around the nominal. */
      for (int ia = 0; ia < na; ++ia) {
        int a = act[ia];
        lo[ia] = lb[k * nu + a] - u[a];
        hi[ia] = ub[k * nu + a] - u[a];
        kk[ia] = 0.0; /* the nominal is feasible: start the box QP there */
      }
      int nf = 0;
      if (box_qp(Quu_k, Qu, lo, hi, na, kk, free_idx, &nf, Lf, grad, step, trial) != 0) {
        failed = 1;
        break;
      }
      memset(kall + k * nu, 0, sizeof(double) * nu);
      for (int ia = 0; ia < na; ++ia) kall[k * nu + act[ia]] = kk[ia];
      memcpy(Qu_all + k * nu, Qu, sizeof(double) * na);
      int same = reuse && nf == nf_all[k];
      for (int f = 0; f < nf && same; ++f) same = is_free[k * nu + free_idx[f]];
      memset(is_free + k * nu, 0, sizeof(int) * nu);
      for (int f = 0; f < nf; ++f) is_free[k * nu + free_idx[f]] = 1; /* compact index */
      nf_all[k] = nf;
      const double *Quu = Quu_k, *Qux = Qux_k;
      double *K = Kall + k * nxu;
      if (same) { /* this knot's gains and P_k are the previous pass's */
        for (int f = 0; f < nf; ++f) memcpy(KF + f * nx, K + act[free_idx[f]] * nx, sizeof(double) * nx);
        memcpy(P, P_all + k * nxx, sizeof(double) * nxx);
      } else {
        /* Gains on the free inputs: K_F = -Quu_FF^-1 Qux_F (all nx right-hand sides at once, rows
         * contiguous); clamped and pinned rows zero. */
        memset(K, 0, sizeof(double) * nxu);
        for (int f = 0; f < nf; ++f)
          for (int b = 0; b < nx; ++b) QuxF[f * nx + b] = Qux[free_idx[f] * nx + b];
        for (int i = 0; i < nf; ++i) { /* L y = -Qux_F */
          double *yi = KF + i * nx;
          for (int b = 0; b < nx; ++b) yi[b] = -QuxF[i * nx + b];
          for (int m = 0; m < i; ++m) {
            double l = Lf[i * nf + m];
            const double *ym = KF + m * nx;
            for (int b = 0; b < nx; ++b) yi[b] -= l * ym[b];
          }
          double inv = 1.0 / Lf[i * nf + i];
          for (int b = 0; b < nx; ++b) yi[b] *= inv;
        }
        for (int i = nf - 1; i >= 0; --i) { /* L' K_F = y */
          double *yi = KF + i * nx;
          for (int m = i + 1; m < nf; ++m) {
            double l = Lf[m * nf + i];
            const double *ym = KF + m * nx;
            for (int b = 0; b < nx; ++b) yi[b] -= l * ym[b];
          }
          double inv = 1.0 / Lf[i * nf + i];
          for (int b = 0; b < nx; ++b) yi[b] *= inv;
        }
        for (int f = 0; f < nf; ++f) memcpy(K + act[free_idx[f]] * nx, KF + f * nx, sizeof(double) * nx);
        /* Value function: P = Qxx + Qux_F' K_F (symmetric); p = Qx + K'(Quu k + Qu) + Qux' k. */
        for (int a = 0; a < nx; ++a) /* upper triangle, mirrored below */
          for (int b = a; b < nx; ++b) P[a * nx + b] = 0.5 * (Qxx_k[a * nx + b] + Qxx_k[b * nx + a]);
        for (int f = 0; f < nf; ++f) {
          const double *qf = QuxF + f * nx, *kf = KF + f * nx;
          for (int a = 0; a < nx; ++a) {
            double qa = qf[a];
            double *Pa = P + a * nx;
            for (int b = a; b < nx; ++b) Pa[b] += qa * kf[b];
          }
        }
        for (int a = 0; a < nx; ++a)
          for (int b = a + 1; b < nx; ++b) P[b * nx + a] = P[a * nx + b];
        memcpy(P_all + k * nxx, P, sizeof(double) * nxx);
        reuse = 0; /* P_k changed: the knots below recompute their quadratic terms */
      }
      for (int ia = 0; ia < na; ++ia) {
        double t = Qu[ia];
        for (int ib = 0; ib < na; ++ib) t += Quu[ia * na + ib] * kk[ib];
        grad[ia] = t;
        dV1 += kk[ia] * Qu[ia];
        dV2 += 0.5 * kk[ia] * (t - Qu[ia]);
      }
      for (int a = 0; a < nx; ++a) {
        double t = Qx[a];
        for (int f = 0; f < nf; ++f) t += KF[f * nx + a] * grad[free_idx[f]];
        for (int ia = 0; ia < na; ++ia) t += Qux[ia * nx + a] * kk[ia];
        p[a] = t;
      }
    }
    if (failed) {
      mu = mu == 0.0 ? 1e-9 : mu * 10.0;
      if (mu > 1e3) {
        status = -1;
        break;
      }
      continue;
    }
    mu_stored = mu; /* every knot's quadratic terms are this pass's */
    double expected = dV1 + dV2;
    if (-expected <= tol * (1.0 + fabs(J))) {
      converged = 1;
      break;
    }
    /* ---- forward pass with line search on the exact cost ---- */
    /* A full step that keeps every free input inside its bounds, and leaves every clamped
     * input's gradient pointing out of the box, satisfies the KKT conditions of the LQ
     * problem: it is the solution, and no confirming backward pass is needed. */
    int accepted = 0, exact = 0;
    for (alpha = 1.0; alpha > 1e-4; alpha *= 0.5) {
      exact = alpha == 1.0;
      memcpy(Xn, x0, sizeof(double) * nx);
      for (int k = 0; k < N; ++k) {
        const double *K = Kall + k * nxu;
        for (int a = 0; a < nx; ++a) dx[a] = Xn[k * nx + a] - X[k * nx + a];
        const int *act = active + k * nu, na = n_active[k];
        for (int a = 0; a < nu; ++a) Un[k * nu + a] = U[k * nu + a]; /* pinned inputs stay */
        for (int ia = 0; ia < na; ++ia) {
          int a = act[ia];
          double t = U[k * nu + a] + alpha * kall[k * nu + a];
          for (int b = 0; b < nx; ++b) t += K[a * nx + b] * dx[b];
          double lo_a = lb[k * nu + a], hi_a = ub[k * nu + a];
          if (is_free[k * nu + ia] && (t < lo_a || t > hi_a)) exact = 0;
          Un[k * nu + a] = clampd(t, lo_a, hi_a);
        }
        if (exact) {
          const double *Quu_k = Quu_all + k * nuu, *Qux_k = Qux_all + k * nxu, *Qu_k = Qu_all + k * nu;
          for (int ia = 0; ia < na && exact; ++ia) {
            if (is_free[k * nu + ia]) continue;
            int a = act[ia];
            double g = Qu_k[ia];
            for (int ib = 0; ib < na; ++ib) g += Quu_k[ia * na + ib] * (Un[k * nu + act[ib]] - U[k * nu + act[ib]]);
            for (int b = 0; b < nx; ++b) g += Qux_k[ia * nx + b] * dx[b];
            double margin = 1e-9 * (1.0 + fabs(Qu_k[ia]));
            if ((Un[k * nu + a] <= lb[k * nu + a] && g < -margin) || (Un[k * nu + a] >= ub[k * nu + a] && g > margin))
              exact = 0;
          }
        }
        Nonzeros e = KNOT_E(k), b = KNOT_B(k);
        rollout_step(nx, &e, &b, active + k * nu, d_pinned + k * nx, Xn + k * nx, Un + k * nu, Xn + (k + 1) * nx);
      }
      double Jn = total_cost(N, nx, nu, Q, R, S, q, r, QN, qN, Xn, Un, col_major);
      double predicted = alpha * dV1 + alpha * alpha * dV2;
      if (Jn < J && (J - Jn) >= 0.1 * (-predicted)) {
        memcpy(X, Xn, sizeof(double) * (size_t)(N + 1) * nx);
        memcpy(U, Un, sizeof(double) * (size_t)N * nu);
        J = Jn;
        accepted = 1;
        break;
      }
    }
    if (!accepted) {
      converged = 1; /* no further decrease available at this accuracy */
      break;
    }
    if (exact) {
      converged = 1;
      break;
    }
  }
  info[0] = iter;
  info[1] = J;
  info[2] = converged;
  info[3] = mu;
  info[4] = alpha;

#undef KNOT_E
#undef KNOT_B
  return status;
}
