// Stage 5 — terrain traversability analysis (paper §5, Eqs. 15–16).
#include "ptinav/traversability.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "ptinav/frames.hpp"

namespace ptinav {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kM2ToMm2 = 1.0e6;  // σ enters Eq. 16 in mm² (docs/traversability.md)

// Newton iterations run for every patch in the batch solve, after the first step
// λ1 = det/c1: enough for λ_min/λ_mid up to ≈ 0.02 (patches across a curb).
constexpr int kBatchNewtonSteps = 3;
// Further passes over a row while some patch of it has not converged.
constexpr int kExtraNewtonSteps = 12;

// Characteristic polynomial q(λ) = det(λI − M) = λ³ − t·λ² + c1·λ − c0 of a symmetric 3×3
// matrix with upper triangle (a, b, c; d, e; f).
struct CharPoly {
  double t, c1, c0;
};

inline CharPoly char_poly(double a, double b, double c, double d, double e, double f) {
  return {a + d + f, a * d - b * b + a * f - c * c + d * f - e * e,
          a * (d * f - e * e) - b * (b * f - c * e) + c * (b * e - c * d)};
}

// One Newton step on q from below the smallest root: on (−∞, λ_min] q is negative,
// increasing and concave, so the iterates rise monotonically to λ_min.
inline double newton_step(const CharPoly& p, double lambda) {
  const double q = ((lambda - p.t) * lambda + p.c1) * lambda - p.c0;
  const double dq = (3.0 * lambda - 2.0 * p.t) * lambda + p.c1;
  return dq > 0.0 ? -q / dq : 0.0;
}

// ‖M·n − λ·n‖² for unit n.
inline double residual_sq(double a, double b, double c, double d, double e, double f, double lambda, double x,
                          double y, double z) {
  const double rx = (a - lambda) * x + b * y + c * z;
  const double ry = b * x + (d - lambda) * y + e * z;
  const double rz = c * x + e * y + (f - lambda) * z;
  return rx * rx + ry * ry + rz * rz;
}

// Accepted residual of an eigenpair relative to the trace (≥ λ_max of a PSD matrix): about
// 500 ε. A pair that meets it is as good as a backward-stable solver's.
constexpr double kResidualTol = 1.0e-13;

// Newton converged when its last step was below this fraction of c1/t (≈ the scale of the
// two large eigenvalues): the remaining error is then of the order of rounding.
constexpr double kNewtonTol = 1.0e-8;

// PatchFitter's per-row scratch: the moment sums of each patch of the row, then the
// batch solver's state.
constexpr int kScratchArrays = 21;  // 10 moment sums + 11 arrays of solver state
// The vertical pass slides from row to row and restarts with direct sums every this many
// rows, which bounds the rounding the height moments can accumulate.
constexpr int kRestartRows = 8;

// One row of the separable box sums of the height channel x (seen cells' heights, 0
// elsewhere): for each of `n` centres c (input index c + L), A0 = Σ_k x, A1 = Σ_k k·x and
// B0 = Σ_k x² over k = −L … L, written as symmetric pairs (c + k, c − k) so that the loops
// vectorize.
void height_box_sums(const double* __restrict__ x, int L, int n, double* __restrict__ A0,
                     double* __restrict__ A1, double* __restrict__ B0) {
  const double* xc = x + L;
  for (int c = 0; c < n; ++c) {
    A0[c] = xc[c];
    A1[c] = 0.0;
    B0[c] = xc[c] * xc[c];
  }
  for (int k = 1; k <= L; ++k) {
    const double kd = k;
    for (int c = 0; c < n; ++c) {
      const double xp = xc[c + k], xm = xc[c - k];
      A0[c] += xp + xm;
      A1[c] += kd * (xp - xm);
      B0[c] += xp * xp + xm * xm;
    }
  }
}

// The same row for the seen mask s (0/1): W0 = Σ_k s, W1 = Σ_k k·s, W2 = Σ_k k²·s. With a
// table (indexed by the 2L+1 seen bits of the row segment, bit i for offset k = i − L)
// each output is one look-up; without one, direct sums as above.
void seen_box_sums(const std::uint8_t* s, const double* w, int L, int n, const std::vector<double>& table,
                   double* __restrict__ W0, double* __restrict__ W1, double* __restrict__ W2) {
  if (!table.empty()) {
    const int side = 2 * L + 1;
    unsigned m = 0;
    for (int i = 0; i < side - 1; ++i) m |= static_cast<unsigned>(s[i] != 0) << (i + 1);
    for (int c = 0; c < n; ++c) {
      m = (m >> 1) | (static_cast<unsigned>(s[c + side - 1] != 0) << (side - 1));
      const double* e = &table[3 * static_cast<std::size_t>(m)];
      W0[c] = e[0];
      W1[c] = e[1];
      W2[c] = e[2];
    }
    return;
  }
  const double* wc = w + L;
  for (int c = 0; c < n; ++c) {
    W0[c] = wc[c];
    W1[c] = 0.0;
    W2[c] = 0.0;
  }
  for (int k = 1; k <= L; ++k) {
    const double kd = k, kk = static_cast<double>(k) * k;
    for (int c = 0; c < n; ++c) {
      const double wp = wc[c + k], wm = wc[c - k];
      W0[c] += wp + wm;
      W1[c] += kd * (wp - wm);
      W2[c] += kk * (wp + wm);
    }
  }
}

// The vertical pass: the horizontal sums of rows centre − L … centre + L (`stride` apart)
// combined with the row offset j into the ten patch moments.
void vertical_sums(const double* W0, const double* W1, const double* W2, const double* A0, const double* A1,
                   const double* B0, int stride, int L, int n, double* __restrict__ sn,
                   double* __restrict__ su, double* __restrict__ sv, double* __restrict__ suu,
                   double* __restrict__ suv, double* __restrict__ svv, double* __restrict__ sh,
                   double* __restrict__ suh, double* __restrict__ svh, double* __restrict__ shh) {
  for (int c = 0; c < n; ++c) {
    sn[c] = W0[c];
    su[c] = W1[c];
    suu[c] = W2[c];
    sh[c] = A0[c];
    suh[c] = A1[c];
    shh[c] = B0[c];
    sv[c] = svv[c] = suv[c] = svh[c] = 0.0;
  }
  for (int j = 1; j <= L; ++j) {
    const double jd = j, jj = static_cast<double>(j) * j;
    const std::ptrdiff_t o = static_cast<std::ptrdiff_t>(j) * stride;
    const double *w0p = W0 + o, *w0m = W0 - o, *w1p = W1 + o, *w1m = W1 - o, *w2p = W2 + o, *w2m = W2 - o;
    const double *a0p = A0 + o, *a0m = A0 - o, *a1p = A1 + o, *a1m = A1 - o, *b0p = B0 + o, *b0m = B0 - o;
    for (int c = 0; c < n; ++c) {
      sn[c] += w0p[c] + w0m[c];
      sv[c] += jd * (w0p[c] - w0m[c]);
      svv[c] += jj * (w0p[c] + w0m[c]);
      su[c] += w1p[c] + w1m[c];
      suv[c] += jd * (w1p[c] - w1m[c]);
      suu[c] += w2p[c] + w2m[c];
      sh[c] += a0p[c] + a0m[c];
      svh[c] += jd * (a0p[c] - a0m[c]);
      suh[c] += a1p[c] + a1m[c];
      shh[c] += b0p[c] + b0m[c];
    }
  }
}

// The vertical pass moved down by one row: each window sum S, first moment T = Σ j·X and
// second moment Q = Σ j²·X of a channel X over rows r − L … r + L becomes that of rows
// r + 1 − L … r + 1 + L from the row entering (x_in = X[r+L+1]) and the row leaving
// (x_out = X[r−L]):
//   S' = S + x_in − x_out,
//   T' = T + L·x_out + (L+1)·x_in − S',
//   Q' = Q − L²·x_out + (L+1)²·x_in − 2·(T + L·x_out + (L+1)·x_in) + S'.
// The weight channels hold integers, so their sums stay exact; the height channels
// accumulate rounding only between the direct restarts of the caller.
void slide_vertical(const double* W0, const double* W1, const double* W2, const double* A0, const double* A1,
                    const double* B0, std::ptrdiff_t in_off, std::ptrdiff_t out_off, int L, int n,
                    double* __restrict__ sn, double* __restrict__ su, double* __restrict__ sv,
                    double* __restrict__ suu, double* __restrict__ suv, double* __restrict__ svv,
                    double* __restrict__ sh, double* __restrict__ suh, double* __restrict__ svh,
                    double* __restrict__ shh) {
  const double l0 = L, l1 = L + 1.0, l0s = l0 * l0, l1s = l1 * l1;
  for (int c = 0; c < n; ++c) {
    const double w0i = W0[c + in_off], w0o = W0[c + out_off];
    const double w1i = W1[c + in_off], w1o = W1[c + out_off];
    const double a0i = A0[c + in_off], a0o = A0[c + out_off];
    const double n1 = sn[c] + w0i - w0o;
    const double t0 = sv[c] + l0 * w0o + l1 * w0i;
    svv[c] = svv[c] - l0s * w0o + l1s * w0i - 2.0 * t0 + n1;
    sv[c] = t0 - n1;
    sn[c] = n1;
    const double u1 = su[c] + w1i - w1o;
    suv[c] = suv[c] + l0 * w1o + l1 * w1i - u1;
    su[c] = u1;
    suu[c] += W2[c + in_off] - W2[c + out_off];
    const double h1 = sh[c] + a0i - a0o;
    svh[c] = svh[c] + l0 * a0o + l1 * a0i - h1;
    sh[c] = h1;
    suh[c] += A1[c + in_off] - A1[c + out_off];
    shh[c] += B0[c + in_off] - B0[c + out_off];
  }
}

// Two-lane (SSE2) and one-lane arithmetic with one interface, so that the batch solve
// below is written once and runs two patches per instruction on x86-64 (SSE2 is part of
// the x86-64 baseline). max(a, b) is "a > b ? a : b" in both, as MAXPD defines it.
struct Lane1 {
  static constexpr int kWidth = 1;
  double v;
  static Lane1 load(const double* p) { return {*p}; }
  static Lane1 set(double x) { return {x}; }
  void store(double* p) const { *p = v; }
  friend Lane1 operator+(Lane1 a, Lane1 b) { return {a.v + b.v}; }
  friend Lane1 operator-(Lane1 a, Lane1 b) { return {a.v - b.v}; }
  friend Lane1 operator*(Lane1 a, Lane1 b) { return {a.v * b.v}; }
  friend Lane1 operator/(Lane1 a, Lane1 b) { return {a.v / b.v}; }
  friend Lane1 sqrt(Lane1 a) { return {std::sqrt(a.v)}; }
  friend Lane1 max(Lane1 a, Lane1 b) { return {a.v > b.v ? a.v : b.v}; }
  friend Lane1 min(Lane1 a, Lane1 b) { return {a.v < b.v ? a.v : b.v}; }
  friend Lane1 abs(Lane1 a) { return {std::abs(a.v)}; }
  static Lane1 load_int(const int* p) { return {static_cast<double>(*p)}; }
  using Mask = bool;
  friend Mask operator>(Lane1 a, Lane1 b) { return a.v > b.v; }
  friend Mask operator<=(Lane1 a, Lane1 b) { return a.v <= b.v; }
  friend Mask operator<(Lane1 a, Lane1 b) { return a.v < b.v; }
  static Mask both(Mask a, Mask b) { return a && b; }
  static Lane1 select(Mask m, Lane1 a, Lane1 b) { return m ? a : b; }
};

#if defined(__SSE2__)
struct Lane2 {
  static constexpr int kWidth = 2;
  __m128d v;
  static Lane2 load(const double* p) { return {_mm_loadu_pd(p)}; }
  static Lane2 set(double x) { return {_mm_set1_pd(x)}; }
  void store(double* p) const { _mm_storeu_pd(p, v); }
  friend Lane2 operator+(Lane2 a, Lane2 b) { return {_mm_add_pd(a.v, b.v)}; }
  friend Lane2 operator-(Lane2 a, Lane2 b) { return {_mm_sub_pd(a.v, b.v)}; }
  friend Lane2 operator*(Lane2 a, Lane2 b) { return {_mm_mul_pd(a.v, b.v)}; }
  friend Lane2 operator/(Lane2 a, Lane2 b) { return {_mm_div_pd(a.v, b.v)}; }
  friend Lane2 sqrt(Lane2 a) { return {_mm_sqrt_pd(a.v)}; }
  friend Lane2 max(Lane2 a, Lane2 b) { return {_mm_max_pd(a.v, b.v)}; }
  friend Lane2 min(Lane2 a, Lane2 b) { return {_mm_min_pd(a.v, b.v)}; }
  friend Lane2 abs(Lane2 a) { return {_mm_andnot_pd(_mm_set1_pd(-0.0), a.v)}; }
  static Lane2 load_int(const int* p) {
    return {_mm_cvtepi32_pd(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p)))};
  }
  struct Mask {
    __m128d m;
  };
  friend Mask operator>(Lane2 a, Lane2 b) { return {_mm_cmpgt_pd(a.v, b.v)}; }
  friend Mask operator<=(Lane2 a, Lane2 b) { return {_mm_cmple_pd(a.v, b.v)}; }
  friend Mask operator<(Lane2 a, Lane2 b) { return {_mm_cmplt_pd(a.v, b.v)}; }
  static Mask both(Mask a, Mask b) { return {_mm_and_pd(a.m, b.m)}; }
  static Lane2 select(Mask m, Lane2 a, Lane2 b) {
    return {_mm_or_pd(_mm_and_pd(m.m, a.v), _mm_andnot_pd(m.m, b.v))};
  }
};
using LaneBase = Lane2;
#else
using LaneBase = Lane1;
#endif

// Batch solve of one row of n patches from their moments m[0 … 9] (Σ1, Σu, Σv, Σuu, Σuv,
// Σvv, Σh, Σuh, Σvh, Σhh): centred scatter M (u = x, v = y, h, all in cells), Newton on
// det(λI − M) from λ1 = c0/c1, the normal as row0 × row1 of M − λI (the solution with n_z
// from the (u, v) block), and a check. A patch that fails the check gets a NaN normal and
// is solved again by the careful scalar path. Each stage is a branch-free pass over the
// row (few live values, no register spills; independent patches overlap in the
// pipeline); `work` holds 10·n doubles of intermediate state.
template <class V>
inline void scatter_lanes(const double* const* m, double* const* w, int c) {
  const V sn = V::load(m[0] + c), su = V::load(m[1] + c), sv = V::load(m[2] + c);
  const V sh = V::load(m[6] + c);
  const V zero = V::set(0.0), one = V::set(1.0), tiny = V::set(std::numeric_limits<double>::min());
  // An empty patch has zero moments, so its 1/N may be anything finite.
  const V inv_n = one / max(sn, one);
  const V mu = su * inv_n, mv = sv * inv_n, mh = sh * inv_n;
  const V a = V::load(m[3] + c) - su * mu, b = V::load(m[4] + c) - su * mv, cc = V::load(m[7] + c) - su * mh;
  const V d = V::load(m[5] + c) - sv * mv, e = V::load(m[8] + c) - sv * mh, f = V::load(m[9] + c) - sh * mh;
  a.store(w[0] + c);
  b.store(w[1] + c);
  cc.store(w[2] + c);
  d.store(w[3] + c);
  e.store(w[4] + c);
  f.store(w[5] + c);
  const V t = a + d + f;
  const V c1 = a * d - b * b + a * f - cc * cc + d * f - e * e;
  const V c0 = a * (d * f - e * e) - b * (b * f - cc * e) + cc * (b * e - cc * d);
  t.store(w[6] + c);
  c1.store(w[7] + c);
  c0.store(w[8] + c);
  V::select(c1 > zero, max(c0 / max(c1, tiny), zero), zero).store(w[9] + c);
}

template <class V>
inline void newton_lanes(double* const* w, double* step, int c) {
  const V zero = V::set(0.0), tiny = V::set(std::numeric_limits<double>::min());
  const V t = V::load(w[6] + c), c1 = V::load(w[7] + c), c0 = V::load(w[8] + c), l = V::load(w[9] + c);
  const V q = ((l - t) * l + c1) * l - c0;
  const V dq = (V::set(3.0) * l - V::set(2.0) * t) * l + c1;
  const V s = V::select(dq > zero, (zero - q) / max(dq, tiny), zero);
  (l + s).store(w[9] + c);
  s.store(step + c);
}

template <class V>
inline void normal_lanes(double* const* w, const double* step, int c, double cell_size_m, double* nx,
                         double* ny, double* nz, double* res) {
  using Mask = typename V::Mask;
  const V zero = V::set(0.0), one = V::set(1.0);
  const V a = V::load(w[0] + c), b = V::load(w[1] + c), cc = V::load(w[2] + c), d = V::load(w[3] + c),
          e = V::load(w[4] + c), f = V::load(w[5] + c), t = V::load(w[6] + c), c1 = V::load(w[7] + c),
          l = V::load(w[9] + c);
  const V al = a - l, dl = d - l;
  const V x = b * e - cc * dl;
  const V y = cc * b - al * e;
  const V z = al * dl - b * b;
  const V nrm2 = x * x + y * y + z * z;
  // Residual of the unnormalised vector: ‖(M − λI)·x‖² ≤ tol²·‖x‖².
  const V rx = al * x + b * y + cc * z;
  const V ry = b * x + dl * y + e * z;
  const V rz = cc * x + e * y + (f - l) * z;
  const V tol = V::set(kResidualTol) * t;
  // Accept: Newton converged (last step tiny against c1/t, the scale of the two large
  // eigenvalues), a healthy n_z, a finite norm and a backward-stable residual. NaNs fail
  // every comparison.
  const Mask ok = V::both(V::both(V::load(step + c) * t <= V::set(kNewtonTol) * c1, z > zero),
                          V::both(nrm2 < V::set(1.0e300), rx * rx + ry * ry + rz * rz <= tol * tol * nrm2));
  const V inv = one / sqrt(V::select(ok, nrm2, one));
  const V nan = V::set(std::numeric_limits<double>::quiet_NaN());
  V::select(ok, x * inv, nan).store(nx + c);
  V::select(ok, y * inv, nan).store(ny + c);
  V::select(ok, z * inv, nan).store(nz + c);
  (max(l, zero) * V::set(cell_size_m * cell_size_m)).store(res + c);
}

void solve_row(const double* sc, double* work, int n, double cell_size_m, double* nx, double* ny, double* nz,
               double* res) {
  const double* m[10];
  double* w[11];
  for (int i = 0; i < 10; ++i) m[i] = sc + static_cast<std::size_t>(i) * n;
  for (int i = 0; i < 11; ++i) w[i] = work + static_cast<std::size_t>(i) * n;
  constexpr int kW = LaneBase::kWidth;
  const int n_wide = n - n % kW;
  for (int c = 0; c < n_wide; c += kW) scatter_lanes<LaneBase>(m, w, c);
  for (int c = n_wide; c < n; ++c) scatter_lanes<Lane1>(m, w, c);
  // Newton passes over the whole row: kBatchNewtonSteps always, then more while any patch
  // of the row has not converged (patches across the edge of a tall box need up to ~8).
  const double* t = w[6];
  const double* c1 = w[7];
  const double* step = w[10];
  for (int it = 0; it < kBatchNewtonSteps + kExtraNewtonSteps; ++it) {
    if (it >= kBatchNewtonSteps) {
      bool pending = false;
      for (int c = 0; c < n; ++c) pending |= !(step[c] * t[c] <= kNewtonTol * c1[c]) && c1[c] > 0.0;
      if (!pending) break;
    }
    for (int c = 0; c < n_wide; c += kW) newton_lanes<LaneBase>(w, w[10], c);
    for (int c = n_wide; c < n; ++c) newton_lanes<Lane1>(w, w[10], c);
  }
  for (int c = 0; c < n_wide; c += kW) normal_lanes<LaneBase>(w, w[10], c, cell_size_m, nx, ny, nz, res);
  for (int c = n_wide; c < n; ++c) normal_lanes<Lane1>(w, w[10], c, cell_size_m, nx, ny, nz, res);
}

// atan(num/den) for num, den ≥ 0 (not both 0) in [0, π/2], to about 2 ulp: the ratio is
// taken as x = min/max ≤ 1 (the complement π/2 − atan covers the rest), reduced once more
// by atan(x) = π/4 + atan((x − 1)/(x + 1)) above tan(π/8), and then atan(x) = x + x·z·P(z),
// z = x², with P the degree-10 polynomial fitted to (atan(x)/x − 1)/z at 64 Chebyshev
// nodes of z ∈ [0, tan²(π/8)] (the function evaluated from its Taylor series). Branch free,
// so that two TIs share every instruction.
template <class V>
inline V atan_ratio(V num, V den) {
  constexpr double kP[] = {-3.33333333333333148e-01, 1.99999999999938782e-01,  -1.42857142843669044e-01,
                           1.11111109908206288e-01,  -9.09090356868395844e-02, 7.69215959114836756e-02,
                           -6.66417927140783017e-02, 5.85527595744545146e-02,  -5.07050404874919564e-02,
                           3.88025651878040681e-02,  -1.86545141024105077e-02};
  const V lo = min(num, den), hi = max(num, den);
  // x = lo/hi; above tan(π/8) the reduced argument (x − 1)/(x + 1) is (lo − hi)/(lo + hi):
  // one division either way.
  const auto mid = V::set(0.41421356237309503) * hi < lo;
  const V xr = V::select(mid, lo - hi, lo) / V::select(mid, lo + hi, hi);
  const V z = xr * xr;
  V p = V::set(kP[10]);
  for (int i = 9; i >= 0; --i) p = p * z + V::set(kP[i]);
  V r = xr + xr * z * p;
  r = V::select(mid, V::set(kPi / 4.0) + r, r);
  return V::select(den < num, V::set(kPi / 2.0) - r, r);
}

// Slope term of Eq. 16 in degrees for unit normals with n_z ≥ 0 (see slope_deg()).
template <class V>
inline V slope_lanes(V nx, V ny, V nz, V cy, V sy, bool conventional) {
  if (conventional) return V::set(rad2deg(1.0)) * atan_ratio(sqrt(nx * nx + ny * ny), nz);
  const V nf = abs(nx * cy + ny * sy);  // |n·f|
  const V nl = abs(ny * cy - nx * sy);  // |n·l|
  // tan|φ| = |n·l|/√((n·f)² + n_z²) (φ = asin(−n·l), unit n), tan|θ| = |n·f|/n_z: both
  // angles lie in [0, 90°], so the larger tangent marks the larger angle and one atan does.
  const V q = sqrt(nf * nf + nz * nz);
  const auto roll_wins = nf * q <= nl * nz;
  return V::set(rad2deg(1.0)) * atan_ratio(V::select(roll_wins, nl, nf), V::select(roll_wins, q, nz));
}

// Eq. 16 for patches i … i + V::kWidth − 1; `step` = 0 evaluates every patch at the
// heading (cy[0], sy[0]).
template <class V>
inline void ti_lanes(const PatchFitter& fit, const double* cy, const double* sy, int step, int i,
                     int min_count, const TraversabilityParams& p, double* out) {
  const V cnt = V::load_int(fit.count().data() + i);
  const V c = step ? V::load(cy + i) : V::set(cy[0]);
  const V s = step ? V::load(sy + i) : V::set(sy[0]);
  const V slope = slope_lanes(V::load(fit.normal_x().data() + i), V::load(fit.normal_y().data() + i),
                              V::load(fit.normal_z().data() + i), c, s, p.conventional);
  const V tau = V::set(p.f1) * slope +
                V::set(p.f2 * kM2ToMm2) * V::load(fit.residual_m2().data() + i) / max(cnt, V::set(1.0));
  V::select(V::set(min_count - 0.5) < cnt, tau, V::set(kNaN)).store(out + i);
}

void ti_batch(const PatchFitter& fit, const double* cy, const double* sy, int step,
              const TraversabilityParams& p, double* out) {
  const int n = fit.rows() * fit.cols();
  const int min_count = min_seen_cells(p);
  constexpr int kW = LaneBase::kWidth;
  const int n_wide = n - n % kW;
  for (int i = 0; i < n_wide; i += kW) ti_lanes<LaneBase>(fit, cy, sy, step, i, min_count, p, out);
  for (int i = n_wide; i < n; ++i) ti_lanes<Lane1>(fit, cy, sy, step, i, min_count, p, out);
}

void orient_up(Eigen::Vector3d& n) {
  // n_z ≥ 0 (docs/traversability.md); a vertical plane is oriented by n_y ≥ 0, then n_x ≥ 0.
  const bool flip = n.z() < 0.0 || (n.z() == 0.0 && (n.y() < 0.0 || (n.y() == 0.0 && n.x() < 0.0)));
  if (flip) n = -n;
}

}  // namespace

void validate(const TraversabilityParams& p) {
  if (p.patch_half_size < 1)
    throw std::invalid_argument("TraversabilityParams.patch_half_size: must be >= 1");
  if (!std::isfinite(p.f1) || p.f1 < 0.0)
    throw std::invalid_argument("TraversabilityParams.f1: must be finite and >= 0");
  if (!std::isfinite(p.f2) || p.f2 < 0.0)
    throw std::invalid_argument("TraversabilityParams.f2: must be finite and >= 0");
  if (!(p.min_seen_fraction > 0.0 && p.min_seen_fraction <= 1.0)) {
    throw std::invalid_argument("TraversabilityParams.min_seen_fraction: must be in (0, 1]");
  }
}

int min_seen_cells(const TraversabilityParams& p) {
  const int side = 2 * p.patch_half_size + 1;
  // The 1e-9 keeps 0.6·81 = 48.6 → 49 and an exact product such as 0.5·4 → 2 from
  // rounding up by a representation error.
  const int n = static_cast<int>(std::ceil(p.min_seen_fraction * side * side - 1.0e-9));
  return std::max(3, n);
}

SmallestEigenpair smallest_eigenpair(const Eigen::Matrix3d& m) {
  const double a = m(0, 0), b = m(0, 1), c = m(0, 2), d = m(1, 1), e = m(1, 2), f = m(2, 2);
  SmallestEigenpair out;
  const CharPoly p = char_poly(a, b, c, d, e, f);
  if (!(p.t > 0.0) || !std::isfinite(p.t)) return out;  // zero matrix: any vector, λ = 0

  double lambda = p.c1 > 0.0 ? std::max(0.0, p.c0 / p.c1) : 0.0;
  const double scale = p.c1 > 0.0 ? p.c1 / p.t : p.t;
  for (int it = 0; it < 100; ++it) {
    const double step = newton_step(p, lambda);
    if (!(step > 0.0)) break;  // monotone from below: no rise means converged (or rounding)
    lambda += step;
    if (step <= 1.0e-15 * scale) break;
  }

  // Null vector of A = M − λI: the longest cross product of two of its rows.
  const Eigen::Vector3d r0(a - lambda, b, c), r1(b, d - lambda, e), r2(c, e, f - lambda);
  const Eigen::Vector3d x01 = r0.cross(r1), x02 = r0.cross(r2), x12 = r1.cross(r2);
  const double n01 = x01.squaredNorm(), n02 = x02.squaredNorm(), n12 = x12.squaredNorm();
  Eigen::Vector3d v = x01;
  double nv = n01;
  if (n02 > nv) {
    v = x02;
    nv = n02;
  }
  if (n12 > nv) {
    v = x12;
    nv = n12;
  }
  if (nv > 0.0 && std::isfinite(nv)) {
    v /= std::sqrt(nv);
    if (residual_sq(a, b, c, d, e, f, lambda, v.x(), v.y(), v.z()) <=
        (kResidualTol * p.t) * (kResidualTol * p.t)) {
      out.vector = v;
      out.value = std::max(0.0, lambda);
      return out;
    }
  }
  // Fallback: iterative QR (a near-double smallest eigenvalue, or a rank-1 matrix).
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(m.selfadjointView<Eigen::Upper>());
  out.vector = es.eigenvectors().col(0).normalized();
  out.value = std::max(0.0, es.eigenvalues()(0));
  return out;
}

PlaneFit fit_plane(const Eigen::Ref<const Points3>& points) {
  const Eigen::Index n = points.rows();
  if (n < 3) throw std::invalid_argument("fit_plane: needs at least 3 points, got " + std::to_string(n));
  if (!points.allFinite()) throw std::invalid_argument("fit_plane: points must be finite");
  // SVD of the centred N×3 matrix A (paper §5), as A = Q·R (Gram–Schmidt, each column
  // projected twice, which keeps R backward stable) and the SVD of the 3×3 R: s3 comes out
  // with an absolute error of about ε·s1, so an exact plane has s3² ≈ ε²·s1² (the scatter
  // route of PatchFitter has ε·s1²).
  const Eigen::Matrix<double, Eigen::Dynamic, 3> a = points.rowwise() - points.colwise().mean();
  Eigen::Matrix<double, Eigen::Dynamic, 3> q = a;
  Eigen::Matrix3d r = Eigen::Matrix3d::Zero();
  for (int j = 0; j < 3; ++j) {
    for (int pass = 0; pass < 2; ++pass) {
      for (int i = 0; i < j; ++i) {
        const double proj = q.col(i).dot(q.col(j));
        q.col(j) -= proj * q.col(i);
        r(i, j) += proj;
      }
    }
    const double norm = q.col(j).norm();
    r(j, j) = norm;
    if (norm > 0.0) {
      q.col(j) /= norm;
    } else {
      q.col(j).setZero();
    }
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(r, Eigen::ComputeFullV);
  PlaneFit fit;
  fit.normal = svd.matrixV().col(2).normalized();
  orient_up(fit.normal);
  const double s3 = svd.singularValues()(2);
  fit.residual_m2 = s3 * s3;
  fit.count = static_cast<int>(n);
  return fit;
}

RollPitch roll_pitch_on_plane(const Eigen::Vector3d& n, double yaw_rad) {
  const double cy = std::cos(yaw_rad), sy = std::sin(yaw_rad);
  const double nf = n.x() * cy + n.y() * sy;   // n·f
  const double nl = -n.x() * sy + n.y() * cy;  // n·l
  RollPitch rp;
  rp.roll_rad = std::asin(std::clamp(-nl, -1.0, 1.0));
  rp.pitch_rad = std::atan2(nf, n.z());
  return rp;
}

double slope_deg(const Eigen::Vector3d& n, double cos_yaw, double sin_yaw, bool conventional) {
  return slope_lanes<Lane1>({n.x()}, {n.y()}, {n.z()}, {cos_yaw}, {sin_yaw}, conventional).v;
}

double traversability_index(const Eigen::Vector3d& normal, double residual_m2, int count, double cos_yaw,
                            double sin_yaw, const TraversabilityParams& params) {
  // Eq. 16: τ = F1·max(|φ|, |θ|)[deg] + F2·σ[mm²]/N.
  return params.f1 * slope_deg(normal, cos_yaw, sin_yaw, params.conventional) +
         params.f2 * (residual_m2 * kM2ToMm2) / count;
}

double traversability_index(const PlaneFit& fit, double yaw_rad, const TraversabilityParams& params) {
  if (fit.count < min_seen_cells(params)) return kNaN;
  return traversability_index(fit.normal, fit.residual_m2, fit.count, std::cos(yaw_rad), std::sin(yaw_rad),
                              params);
}

// --- PatchFitter ---------------------------------------------------------------------

PatchFitter::PatchFitter(int patch_half_size) : half_(patch_half_size) {
  if (patch_half_size < 1) throw std::invalid_argument("PatchFitter: patch_half_size must be >= 1");
  // Seen-bit table of the horizontal pass for patches up to 11 cells wide (2048 × 3).
  const int side = 2 * half_ + 1;
  if (side <= 11) {
    mask_table_.assign(3 * (std::size_t{1} << side), 0.0);
    for (unsigned m = 0; m < (1u << side); ++m) {
      for (int i = 0; i < side; ++i) {
        if (m & (1u << i)) {
          const double k = i - half_;
          mask_table_[3 * m] += 1.0;
          mask_table_[3 * m + 1] += k;
          mask_table_[3 * m + 2] += k * k;
        }
      }
    }
  }
}

PlaneFit PatchFitter::plane(int r, int c) const {
  if (r < 0 || r >= rows_ || c < 0 || c >= cols_)
    throw std::out_of_range("PatchFitter::plane: cell outside the fitted rectangle");
  const std::size_t i = static_cast<std::size_t>(r) * cols_ + c;
  PlaneFit p;
  p.normal = Eigen::Vector3d(nx_[i], ny_[i], nz_[i]);
  p.residual_m2 = res_[i];
  p.count = count_[i];
  return p;
}

void PatchFitter::fit(const Eigen::Ref<const GridD>& elevation, const Eigen::Ref<const GridU8>& seen,
                      double cell_size_m, int row0, int col0, int rows, int cols, int min_count) {
  const int grid_rows = static_cast<int>(elevation.rows());
  const int grid_cols = static_cast<int>(elevation.cols());
  if (seen.rows() != elevation.rows() || seen.cols() != elevation.cols()) {
    throw std::invalid_argument("PatchFitter::fit: elevation and seen differ in shape");
  }
  if (!(cell_size_m > 0.0) || !std::isfinite(cell_size_m)) {
    throw std::invalid_argument("PatchFitter::fit: cell_size_m must be finite and > 0");
  }
  if (rows < 0 || cols < 0 || row0 < 0 || col0 < 0 || row0 + rows > grid_rows || col0 + cols > grid_cols) {
    throw std::invalid_argument("PatchFitter::fit: rectangle outside the grid");
  }
  min_count = std::max(3, min_count);
  const int L = half_;
  rows_ = rows;
  cols_ = cols;
  fallbacks_ = 0;
  const std::size_t total = static_cast<std::size_t>(rows) * cols;
  nx_.assign(total, kNaN);
  ny_.assign(total, kNaN);
  nz_.assign(total, kNaN);
  res_.assign(total, kNaN);
  count_.assign(total, -1);

  // Centres whose patch lies inside the grid.
  const int r_lo = std::max(row0, L), r_hi = std::min(row0 + rows, grid_rows - L);
  const int c_lo = std::max(col0, L), c_hi = std::min(col0 + cols, grid_cols - L);
  if (r_lo >= r_hi || c_lo >= c_hi) return;
  const int out_rows = r_hi - r_lo, out_cols = c_hi - c_lo;
  const int strip_rows = out_rows + 2 * L, strip_cols = out_cols + 2 * L;
  const int sr0 = r_lo - L, sc0 = c_lo - L;

  // Heights relative to the mean seen height of the strip, in cell units: the scatter is
  // translation invariant and isotropic scaling keeps the normal, while the moments stay
  // small enough that centring them costs few digits.
  double sum_h = 0.0;
  long n_seen = 0;
  for (int r = 0; r < strip_rows; ++r) {
    for (int c = 0; c < strip_cols; ++c) {
      if (seen(sr0 + r, sc0 + c)) {
        const double h = elevation(sr0 + r, sc0 + c);
        if (!std::isfinite(h))
          throw std::invalid_argument("PatchFitter::fit: a seen cell has a non-finite elevation");
        sum_h += h;
        ++n_seen;
      }
    }
  }
  const double h_ref = n_seen > 0 ? sum_h / static_cast<double>(n_seen) : 0.0;
  const double inv_cs = 1.0 / cell_size_m;

  const std::size_t strip = static_cast<std::size_t>(strip_rows) * strip_cols;
  w_.resize(strip);
  hw_.resize(strip);
  seen_.resize(strip);
  for (int r = 0; r < strip_rows; ++r) {
    for (int c = 0; c < strip_cols; ++c) {
      const std::size_t i = static_cast<std::size_t>(r) * strip_cols + c;
      const bool s = seen(sr0 + r, sc0 + c) != 0;
      w_[i] = s ? 1.0 : 0.0;
      hw_[i] = s ? (elevation(sr0 + r, sc0 + c) - h_ref) * inv_cs : 0.0;
      seen_[i] = s ? 1 : 0;
    }
  }

  // Horizontal pass: per strip row and centre column, Σ_k k^p·(w, h, h²) over the 2L+1
  // cells of the row, k the column offset from the centre (direct sums: each output has
  // the rounding of 2L+1 terms only).
  const std::size_t hsize = static_cast<std::size_t>(strip_rows) * out_cols;
  for (auto* v : {&a0_, &a1_, &b0_, &w0_, &w1_, &w2_}) v->resize(hsize);
  for (int r = 0; r < strip_rows; ++r) {
    const std::size_t in = static_cast<std::size_t>(r) * strip_cols;
    const std::size_t out = static_cast<std::size_t>(r) * out_cols;
    seen_box_sums(&seen_[in], &w_[in], L, out_cols, mask_table_, &w0_[out], &w1_[out], &w2_[out]);
    height_box_sums(&hw_[in], L, out_cols, &a0_[out], &a1_[out], &b0_[out]);
  }

  // Vertical pass, then the batch solve, one output row at a time.
  scratch_.resize(static_cast<std::size_t>(kScratchArrays) * out_cols);
  double* sc = scratch_.data();
  auto arr = [&](int i) { return sc + static_cast<std::size_t>(i) * out_cols; };
  double *sn = arr(0), *su = arr(1), *sv = arr(2), *suu = arr(3), *suv = arr(4), *svv = arr(5), *sh = arr(6),
         *suh = arr(7), *svh = arr(8), *shh = arr(9);
  for (int orow = 0; orow < out_rows; ++orow) {
    // Rows of the horizontal sums around the centre row: Σ_j j^p over the 2L+1 rows, j the
    // row offset; (W0, W1, W2) give Σ1, Σu, Σuu and with j: Σv, Σuv, Σvv; (A0, A1, B0)
    // give Σh, Σuh, Σhh and with j: Σvh.
    if (orow % kRestartRows == 0) {
      const std::size_t centre = static_cast<std::size_t>(orow + L) * out_cols;
      vertical_sums(&w0_[centre], &w1_[centre], &w2_[centre], &a0_[centre], &a1_[centre], &b0_[centre],
                    out_cols, L, out_cols, sn, su, sv, suu, suv, svv, sh, suh, svh, shh);
    } else {
      // Previous centre row orow − 1 + L: row orow + 2L enters, row orow − 1 leaves.
      const std::ptrdiff_t in_off = static_cast<std::ptrdiff_t>(orow + 2 * L) * out_cols;
      const std::ptrdiff_t out_off = static_cast<std::ptrdiff_t>(orow - 1) * out_cols;
      slide_vertical(w0_.data(), w1_.data(), w2_.data(), a0_.data(), a1_.data(), b0_.data(), in_off, out_off,
                     L, out_cols, sn, su, sv, suu, suv, svv, sh, suh, svh, shh);
    }
    const std::size_t out_base = static_cast<std::size_t>(r_lo - row0 + orow) * cols + (c_lo - col0);
    solve_row(sc, sc + static_cast<std::size_t>(10) * out_cols, out_cols, cell_size_m, &nx_[out_base],
              &ny_[out_base], &nz_[out_base], &res_[out_base]);
    for (int c = 0; c < out_cols; ++c) {
      const std::size_t o = out_base + c;
      const int count = static_cast<int>(sn[c] + 0.5);
      count_[o] = count;
      if (count < min_count) {
        nx_[o] = ny_[o] = nz_[o] = res_[o] = kNaN;
      } else if (!(nz_[o] > 0.0)) {
        // The batch solve flagged this patch (NaN normal): solve it the careful way.
        const double inv_n = 1.0 / sn[c];
        const double mu = su[c] * inv_n, mv = sv[c] * inv_n, mh = sh[c] * inv_n;
        Eigen::Matrix3d m;
        m(0, 0) = suu[c] - su[c] * mu;
        m(0, 1) = suv[c] - su[c] * mv;
        m(0, 2) = suh[c] - su[c] * mh;
        m(1, 1) = svv[c] - sv[c] * mv;
        m(1, 2) = svh[c] - sv[c] * mh;
        m(2, 2) = shh[c] - sh[c] * mh;
        m(1, 0) = m(0, 1);
        m(2, 0) = m(0, 2);
        m(2, 1) = m(1, 2);
        const SmallestEigenpair ep = smallest_eigenpair(m);
        Eigen::Vector3d v = ep.vector;
        orient_up(v);
        nx_[o] = v.x();
        ny_[o] = v.y();
        nz_[o] = v.z();
        res_[o] = ep.value * cell_size_m * cell_size_m;
        ++fallbacks_;
      }
    }
  }
}

void traversability(const Eigen::Ref<const GridD>& elevation, const Eigen::Ref<const GridU8>& seen,
                    double cell_size_m, double yaw_rad, const TraversabilityParams& params,
                    Eigen::Ref<GridD> out) {
  validate(params);
  if (out.rows() != elevation.rows() || out.cols() != elevation.cols()) {
    throw std::invalid_argument("traversability: out must have the shape of elevation");
  }
  if (!std::isfinite(yaw_rad)) throw std::invalid_argument("traversability: yaw_rad must be finite");
  const int n_min = min_seen_cells(params);
  PatchFitter fitter(params.patch_half_size);
  const int rows = static_cast<int>(elevation.rows()), cols = static_cast<int>(elevation.cols());
  fitter.fit(elevation, seen, cell_size_m, 0, 0, rows, cols, n_min);
  const double cy = std::cos(yaw_rad), sy = std::sin(yaw_rad);
  if (out.outerStride() == cols && out.innerStride() == 1) {
    ti_batch(fitter, &cy, &sy, 0, params, out.data());
  } else {
    GridD tmp(rows, cols);
    ti_batch(fitter, &cy, &sy, 0, params, tmp.data());
    out = tmp;
  }
}

void evaluate_traversability(const PatchFitter& fitter, const double* cos_yaw, const double* sin_yaw,
                             const TraversabilityParams& params, double* ti) {
  ti_batch(fitter, cos_yaw, sin_yaw, 1, params, ti);
}

}  // namespace ptinav
