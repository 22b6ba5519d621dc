// PP §4 recurrent smoothing.
#include "sensor/pp/smoothing.hpp"

#include <cmath>

namespace sinsid::sensor::pp {
namespace {

/// Steady-state Kalman gains of the local linear trend model (PP §4):
/// x = [level, slope], F = [[1,1],[0,1]], H = [1,0], Q = diag(ql, qs) R, R = 1.
void LocalTrendGains(double ql, double qs, double* k1, double* k2) {
  double p00 = 1.0, p01 = 0.0, p11 = 1.0;
  double g1 = 0.0, g2 = 0.0;
  for (int it = 0; it < 1000000; ++it) {
    // Predict: F P F' + Q.
    const double m00 = p00 + 2.0 * p01 + p11 + ql, m01 = p01 + p11, m11 = p11 + qs;
    const double s = m00 + 1.0;
    const double n1 = m00 / s, n2 = m01 / s;
    // Update: (I - K H) M.
    p00 = (1.0 - n1) * m00;
    p01 = (1.0 - n1) * m01;
    p11 = m11 - n2 * m01;
    const bool done = std::fabs(n1 - g1) < 1e-15 && std::fabs(n2 - g2) < 1e-15;
    g1 = n1;
    g2 = n2;
    if (done) break;
  }
  *k1 = g1;
  *k2 = g2;
}

// Recurrent smoothing of channel c (PP §4).
double Smooth(SmootherState& s, const SmoothingParams& sp, int c, double x) {
  const auto cu = static_cast<size_t>(c);
  if (!s.init[cu]) {
    s.s1[cu] = x;
    s.s2[cu] = sp.structure == SmootherStructure::kExponential ? x : 0.0;
    s.init[cu] = true;
    return x;
  }
  if (sp.structure == SmootherStructure::kExponential) {
    s.s1[cu] += sp.k1 * (x - s.s1[cu]);
    if (sp.order == 1) return s.s1[cu];
    s.s2[cu] += sp.k1 * (s.s1[cu] - s.s2[cu]);  // Brown: level = 2 s1 - s2
    return 2.0 * s.s1[cu] - s.s2[cu];
  }
  if (sp.order == 1) {
    s.s1[cu] += sp.k1 * (x - s.s1[cu]);
    return s.s1[cu];
  }
  const double pred = s.s1[cu] + s.s2[cu];  // local linear trend: s1 level, s2 slope
  const double e = x - pred;
  s.s1[cu] = pred + sp.k1 * e;
  s.s2[cu] += sp.k2 * e;
  return s.s1[cu];
}

}  // namespace

SmoothingParams MakeSmoothingParams(const PrimaryProcessingConfig::Smoothing& sm) {
  SmoothingParams p;
  p.structure = sm.structure;
  p.order = sm.order;
  if (sm.structure == SmootherStructure::kExponential) {
    p.k1 = sm.alpha;
    p.k2 = 0.0;
  } else if (sm.order == 1) {
    const double q = sm.q_over_r_level;  // steady-state local-level gain (PP eq. 4.2)
    p.k1 = 0.5 * (-q + std::sqrt(q * q + 4.0 * q));
    p.k2 = 0.0;
  } else {
    LocalTrendGains(sm.q_over_r_level, sm.q_over_r_slope, &p.k1, &p.k2);
  }
  return p;
}

// Recurrent smoothing of all channels (PP §4), the structure switch hoisted
// out of the channel loop.
void SmoothAll(SmootherState& s, const SmoothingParams& sp, const double* x, double* out) {
  if (!s.ready) {
    bool ready = true;
    for (int c = 0; c < kNumChannels; ++c) {
      out[c] = Smooth(s, sp, c, x[c]);
      ready = ready && s.init[static_cast<size_t>(c)];
    }
    s.ready = ready;
    return;
  }
  const double k1 = sp.k1, k2 = sp.k2;
  if (sp.order == 1) {  // exponential and local-level Kalman share the recursion
    for (size_t c = 0; c < kNumChannels; ++c) {
      s.s1[c] += k1 * (x[c] - s.s1[c]);
      out[c] = s.s1[c];
    }
  } else if (sp.structure == SmootherStructure::kExponential) {
    for (size_t c = 0; c < kNumChannels; ++c) {
      s.s1[c] += k1 * (x[c] - s.s1[c]);
      s.s2[c] += k1 * (s.s1[c] - s.s2[c]);  // Brown: level = 2 s1 - s2
      out[c] = 2.0 * s.s1[c] - s.s2[c];
    }
  } else {
    for (size_t c = 0; c < kNumChannels; ++c) {
      const double pred = s.s1[c] + s.s2[c];  // local linear trend: s1 level, s2 slope
      const double e = x[c] - pred;
      s.s1[c] = pred + k1 * e;
      s.s2[c] += k2 * e;
      out[c] = s.s1[c];
    }
  }
}

}  // namespace sinsid::sensor::pp
