// Same-machine C++ reference for the unconstrained minimum-snap bench
// (`benches/minsnap_unconstrained.rs`): MINCO's method (Wang et al.,
// "Geometrically Constrained Trajectory Optimization for Multicopters",
// IEEE T-RO 2022), written here from the paper's formulation; it is not
// MINCO's code.
//
// Problem (as the Rust bench): 3-D, degree 7 (minimum snap, s = 4), M
// segments with durations T_i, waypoints q_0..q_M, rest to rest (v = a =
// j = 0 at both ends). The optimum is the unique piecewise polynomial
// p_i(t) = sum_k c_{i,k} t^k (t in [0, T_i], local time in seconds) that
// meets the boundary conditions, the waypoints and C6 continuity at every
// joint: 8M linear conditions on the 8M x 3 coefficients. They are
// written as one banded matrix in the row order that keeps every diagonal
// entry nonzero without pivoting (per joint: the 4th, 5th and 6th
// derivative continuity, the waypoint, then the 0th..3rd derivative
// continuity), factorised by banded LU without pivoting and solved for the
// three axes. Each call rebuilds the matrix, factorises and solves, into
// buffers allocated once (as MINCO's setConditions / setParameters).
//
// Build and run: `benches/reference/run.sh` (g++ -O3, the default x86-64
// target, like cargo's release profile). Output: one line per M with the
// median time per solve over 31 batches, and two self-checks (the 1-D
// one-segment known answer 100800 D^2 / T^7 and the residual of every
// condition, evaluated from the polynomials, not from the matrix).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

namespace {

// Falling factorial k (k-1) ... (k-d+1): the d-th derivative of t^k is
// ff(k, d) t^(k-d).
double ff(int k, int d) {
  double v = 1.0;
  for (int j = 0; j < d; ++j) v *= static_cast<double>(k - j);
  return v;
}

// Band storage of an n x n matrix with lower bandwidth p and upper q:
// entry (i, j) at data[(j - i + p) + i * (p + q + 1)], |j - i| in range.
struct Band {
  int n = 0, p = 0, q = 0;
  std::vector<double> data;
  void resize(int n_, int p_, int q_) {
    n = n_;
    p = p_;
    q = q_;
    data.assign(static_cast<size_t>(n) * (p + q + 1), 0.0);
  }
  void zero() { std::fill(data.begin(), data.end(), 0.0); }
  double& at(int i, int j) { return data[(j - i + p) + static_cast<size_t>(i) * (p + q + 1)]; }
  // LU without pivoting, in place.
  void factorise() {
    for (int k = 0; k < n; ++k) {
      const double piv = at(k, k);
      const int iend = std::min(k + p, n - 1);
      const int jend = std::min(k + q, n - 1);
      for (int i = k + 1; i <= iend; ++i) {
        double& lik = at(i, k);
        if (lik == 0.0) continue;
        lik /= piv;
        const double l = lik;
        for (int j = k + 1; j <= jend; ++j) at(i, j) -= l * at(k, j);
      }
    }
  }
  // Solves L U x = b for `cols` right-hand sides stored row-major (b[i *
  // cols + c]), in place.
  void solve(double* b, int cols) {
    for (int i = 0; i < n; ++i) {
      const int j0 = std::max(0, i - p);
      for (int j = j0; j < i; ++j) {
        const double l = at(i, j);
        for (int c = 0; c < cols; ++c) b[i * cols + c] -= l * b[j * cols + c];
      }
    }
    for (int i = n - 1; i >= 0; --i) {
      const int j1 = std::min(n - 1, i + q);
      for (int j = i + 1; j <= j1; ++j) {
        const double u = at(i, j);
        for (int c = 0; c < cols; ++c) b[i * cols + c] -= u * b[j * cols + c];
      }
      const double d = at(i, i);
      for (int c = 0; c < cols; ++c) b[i * cols + c] /= d;
    }
  }
};

struct Solver {
  int m = 0;
  Band a;
  std::vector<double> b;  // 8M x 3, row-major; the coefficients on exit

  explicit Solver(int m_) : m(m_) {
    a.resize(8 * m, 8, 8);
    b.assign(static_cast<size_t>(24) * m, 0.0);
  }

  // Rebuilds, factorises and solves. `q`: (M + 1) x 3 waypoints, `t`: M
  // durations. Rest to rest.
  void solve(const std::vector<double>& q, const std::vector<double>& t) {
    a.zero();
    std::fill(b.begin(), b.end(), 0.0);
    // start: derivative d of p_0 at 0 is d! c_{0,d}
    for (int d = 0; d < 4; ++d) a.at(d, d) = ff(d, d);
    for (int c = 0; c < 3; ++c) b[c] = q[c];
    double pw[8];
    for (int i = 0; i < m; ++i) {
      pw[0] = 1.0;
      for (int k = 1; k < 8; ++k) pw[k] = pw[k - 1] * t[i];
      const int col = 8 * i;
      // derivative d of p_i at T_i, coefficient k: ff(k, d) T^(k-d)
      auto row_end = [&](int r, int d) {
        for (int k = d; k < 8; ++k) a.at(r, col + k) = ff(k, d) * pw[k - d];
      };
      if (i + 1 < m) {
        const int r = 8 * i + 4;
        const int next = col + 8;
        for (int j = 0; j < 3; ++j) {  // derivatives 4, 5, 6
          const int d = 4 + j;
          row_end(r + j, d);
          a.at(r + j, next + d) = -ff(d, d);
        }
        row_end(r + 3, 0);  // the waypoint
        for (int c = 0; c < 3; ++c) b[(r + 3) * 3 + c] = q[(i + 1) * 3 + c];
        for (int d = 0; d < 4; ++d) {  // derivatives 0..3
          row_end(r + 4 + d, d);
          a.at(r + 4 + d, next + d) = -ff(d, d);
        }
      } else {
        const int r = 8 * m - 4;
        for (int d = 0; d < 4; ++d) row_end(r + d, d);
        for (int c = 0; c < 3; ++c) b[r * 3 + c] = q[m * 3 + c];
      }
    }
    a.factorise();
    a.solve(b.data(), 3);
  }
};

// d-th derivative of the polynomial with coefficients c[0..8) (stride
// `stride`) at t.
double deriv(const double* c, int stride, int d, double t) {
  double v = 0.0, pw = 1.0;
  for (int k = d; k < 8; ++k) {
    v += c[k * stride] * ff(k, d) * pw;
    pw *= t;
  }
  return v;
}

// Largest violation of the conditions, from the polynomials, relative to
// the waypoints' size.
double residual(const Solver& s, const std::vector<double>& q, const std::vector<double>& t) {
  const int m = s.m;
  double worst = 0.0, scale = 1.0;
  for (double v : q) scale = std::max(scale, std::fabs(v));
  for (int c = 0; c < 3; ++c) {
    auto coef = [&](int i) { return &s.b[(8 * i) * 3 + c]; };
    for (int d = 0; d < 4; ++d) {
      const double want = d == 0 ? q[c] : 0.0;
      worst = std::max(worst, std::fabs(deriv(coef(0), 3, d, 0.0) - want));
      const double goal = d == 0 ? q[m * 3 + c] : 0.0;
      worst = std::max(worst, std::fabs(deriv(coef(m - 1), 3, d, t[m - 1]) - goal));
    }
    for (int i = 0; i + 1 < m; ++i) {
      worst = std::max(worst, std::fabs(deriv(coef(i), 3, 0, t[i]) - q[(i + 1) * 3 + c]));
      for (int d = 0; d < 7; ++d) {
        const double l = deriv(coef(i), 3, d, t[i]);
        const double r = deriv(coef(i + 1), 3, d, 0.0);
        worst = std::max(worst, std::fabs(l - r) / std::max(1.0, std::fabs(l)));
      }
    }
  }
  return worst / scale;
}

// 1-D rest to rest over D = 1 in T = 1, one segment: snap energy 100800.
double known_answer() {
  Solver s(1);
  std::vector<double> q = {0.0, 0.0, 0.0, 1.0, 0.0, 0.0};
  std::vector<double> t = {1.0};
  s.solve(q, t);
  // integral over [0, 1] of (sum_k c_k ff(k, 4) t^(k-4))^2, exactly
  double e = 0.0;
  for (int j = 4; j < 8; ++j)
    for (int k = 4; k < 8; ++k)
      e += s.b[j * 3] * s.b[k * 3] * ff(j, 4) * ff(k, 4) / static_cast<double>(j + k - 7);
  return e;
}

}  // namespace

int main(int argc, char** argv) {
  const double seconds = argc > 1 ? std::atof(argv[1]) : 0.5;
  const double e = known_answer();
  std::printf("known answer: snap energy %.9f (want 100800), relative error %.2e\n", e,
              std::fabs(e - 100800.0) / 100800.0);
  bool ok = std::fabs(e - 100800.0) <= 1e-6 * 100800.0;
  for (int m : {2, 10, 128, 1000}) {
    std::mt19937_64 rng(static_cast<unsigned long long>(m));
    std::uniform_real_distribution<double> xy(-10.0, 10.0), z(0.0, 5.0), dur(0.5, 2.0);
    std::vector<double> q(static_cast<size_t>(3) * (m + 1)), t(m);
    for (int i = 0; i <= m; ++i) {
      q[i * 3] = xy(rng);
      q[i * 3 + 1] = xy(rng);
      q[i * 3 + 2] = z(rng);
    }
    for (int i = 0; i < m; ++i) t[i] = dur(rng);
    Solver s(m);
    s.solve(q, t);
    const double res = residual(s, q, t);
    ok = ok && res < 1e-6;
    // calls per batch so that a batch takes about seconds / 31
    using clock = std::chrono::steady_clock;
    long calls = 1;
    for (;;) {
      const auto t0 = clock::now();
      for (long k = 0; k < calls; ++k) s.solve(q, t);
      const double el = std::chrono::duration<double>(clock::now() - t0).count();
      if (el > seconds / 31.0) break;
      calls *= 2;
    }
    std::vector<double> per;
    double sink = 0.0;
    for (int batch = 0; batch < 31; ++batch) {
      const auto t0 = clock::now();
      for (long k = 0; k < calls; ++k) {
        s.solve(q, t);
        sink += s.b[0];
      }
      per.push_back(std::chrono::duration<double>(clock::now() - t0).count() / calls);
    }
    std::sort(per.begin(), per.end());
    std::printf("M = %4d: median %.4g us per solve (quartiles %.4g, %.4g; %ld calls x 31 batches), residual %.2e%s\n",
                m, per[15] * 1e6, per[7] * 1e6, per[23] * 1e6, calls, res, sink == 0.123 ? " " : "");
  }
  std::printf("%s\n", ok ? "self-checks passed" : "SELF-CHECK FAILED");
  return ok ? 0 : 1;
}
