#include "sinsid/noise/noise_model.hpp"

#include <ceres/ceres.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <memory>
#include <cstdio>
#include <cstdlib>
#include <limits>

#include "sinsid/core/conventions.hpp"

namespace sinsid::noise {

const char* ToString(SensorKind k) { return k == SensorKind::kGyro ? "gyro" : "accel"; }

const char* ToString(TermKind k) {
  switch (k) {
    case TermKind::kQuantization: return "quantization";
    case TermKind::kWhite: return "white";
    case TermKind::kBiasInstability: return "bias_instability";
    case TermKind::kRateRandomWalk: return "rate_random_walk";
    case TermKind::kRateRamp: return "rate_ramp";
    case TermKind::kGaussMarkov: return "gauss_markov";
  }
  return "?";
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// IEEE Std 952-1997 Table C.1: flicker (bias instability) plateau AVAR = (2 ln 2 / pi) B^2.
constexpr double kBiasInstabilityFactor = 2.0 * 0.69314718055994530942 / kPi;

int NumParams(TermKind k) { return k == TermKind::kGaussMarkov ? 2 : 1; }

// AVAR of one term at averaging factor m. p[0] = ln(value^2); GM: p[1] = ln(tau_c).
template <class T>
T TermAvarT(TermKind k, const T* p, double m, double tau0) {
  using std::exp;
  using std::expm1;
  const double tau = m * tau0;
  switch (k) {
    case TermKind::kQuantization: return 3.0 * exp(p[0]) / (tau * tau);
    case TermKind::kWhite: return exp(p[0]) / tau;
    case TermKind::kBiasInstability: return kBiasInstabilityFactor * exp(p[0]);
    // Sampled random walk: AVAR = K^2 tau0 (2 m^2 + 1) / (6 m) (exact; -> K^2 tau / 3).
    case TermKind::kRateRandomWalk: return exp(p[0]) * tau0 * (2.0 * m * m + 1.0) / (6.0 * m);
    case TermKind::kRateRamp: return 0.5 * exp(p[0]) * tau * tau;
    case TermKind::kGaussMarkov: {
      // Sampled GM = AR(1), phi = exp(-tau0 / tau_c); Var(block mean) minus
      // Cov(adjacent block means), both in closed form (docs/noise.md sec. 2).
      const T s2 = exp(p[0]);
      const T x = tau0 * exp(-p[1]);
      const T u = -expm1(-x);         // 1 - phi, accurate for tau_c >> tau0
      const T phi = 1.0 - u;
      const T one_m = -expm1(-m * x); // 1 - phi^m
      const T vb = m + 2.0 * phi * (m * u - one_m) / (u * u);
      const T cb = phi * one_m * one_m / (u * u);
      return s2 * (vb - cb) / (m * m);
    }
  }
  return T(0.0);
}

double ShapeAvar(TermKind k, double m, double tau0, double tau_c) {
  const double p[2] = {0.0, std::log(tau_c > 0.0 ? tau_c : 1.0)};
  return TermAvarT<double>(k, p, m, tau0);
}

struct LayoutTerm {
  TermKind kind;
  int offset;
};

struct AllanResidual {
  const std::vector<LayoutTerm>* layout;
  double m, tau0, log_avar, weight;
  template <class T>
  bool operator()(T const* const* params, T* r) const {
    T sum(0.0);
    for (const LayoutTerm& t : *layout) sum += TermAvarT<T>(t.kind, params[0] + t.offset, m, tau0);
    if (!(sum > T(0.0))) return false;  // let the solver back off
    using std::log;
    r[0] = (log(sum) - log_avar) * weight;
    return true;
  }
};

struct AcfResidual {
  const std::vector<LayoutTerm>* layout;
  bool offset;
  int offset_index;
  double lag_s, value, inv_se;
  template <class T>
  bool operator()(T const* const* params, T* r) const {
    using std::exp;
    T sum(0.0);
    for (const LayoutTerm& t : *layout) {
      const T* p = params[0] + t.offset;
      sum += exp(p[0]) * exp(-lag_s * exp(-p[1]));  // Eq. (10): R(t) = sigma^2 exp(-t / tau_c)
    }
    if (offset) sum += params[0][offset_index];
    r[0] = (sum - value) * inv_se;
    return true;
  }
};

// Covariance of the parameters at the solution from the Jacobian; parameters
// on a bound are held fixed (zero variance, flagged).
Eigen::MatrixXd ParameterCovariance(ceres::Problem* problem, double* x, int P, const std::vector<bool>& fixed,
                                    double scale) {
  ceres::CRSMatrix crs;
  double cost = 0.0;
  ceres::Problem::EvaluateOptions eo;
  eo.apply_loss_function = false;
  problem->Evaluate(eo, &cost, nullptr, nullptr, &crs);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(crs.num_rows, crs.num_cols);
  for (int i = 0; i < crs.num_rows; ++i)
    for (int k = crs.rows[i]; k < crs.rows[i + 1]; ++k) J(i, crs.cols[k]) = crs.values[k];
  std::vector<int> free_idx;
  for (int j = 0; j < P; ++j)
    if (!fixed[j]) free_idx.push_back(j);
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(P, P);
  if (free_idx.empty()) return cov;
  Eigen::MatrixXd Jf(J.rows(), static_cast<Eigen::Index>(free_idx.size()));
  for (size_t j = 0; j < free_idx.size(); ++j) Jf.col(static_cast<Eigen::Index>(j)) = J.col(free_idx[j]);
  const Eigen::MatrixXd H = Jf.transpose() * Jf;
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::VectorXd s = svd.singularValues();
  Eigen::VectorXd sinv = Eigen::VectorXd::Zero(s.size());
  for (Eigen::Index i = 0; i < s.size(); ++i)
    if (s[i] > 1e-12 * s[0]) sinv[i] = 1.0 / s[i];
  const Eigen::MatrixXd Hinv = svd.matrixV() * sinv.asDiagonal() * svd.matrixU().transpose();
  for (size_t a = 0; a < free_idx.size(); ++a)
    for (size_t b = 0; b < free_idx.size(); ++b)
      cov(free_idx[a], free_idx[b]) = Hinv(static_cast<Eigen::Index>(a), static_cast<Eigen::Index>(b)) * scale;
  (void)x;
  return cov;
}

// sum_{m=-inf}^{inf} a^|m| b^|m+d| for a = exp(la), b = exp(lb) in (0, 1), d >= 0:
// the geometric series split at m = -d and m = 0,
//   [b^d + a^d a b] / (1 - a b) + a (b^d - a^d) / (b - a),
// the last term written as a hi^(d-1) expm1(-d |delta|) / expm1(-|delta|),
// hi = max(a, b), delta = lb - la (-> d a^d for a = b): bounded factors only,
// stable for correlation times far above the sample step and for lags of 10^5.
double Ar1ProductSum(double la, double lb, double d) {
  const double ad = std::exp(d * la), bd = std::exp(d * lb);
  const double one_minus_ab = -std::expm1(la + lb);
  const double ad_abs = std::fabs(lb - la), hi = std::max(la, lb);
  const double ratio = ad_abs == 0.0 ? d : std::expm1(-d * ad_abs) / std::expm1(-ad_abs);
  const double mid = d == 0.0 ? 0.0 : std::exp(la + (d - 1.0) * hi) * ratio;
  return (bd + ad * std::exp(la + lb)) / one_minus_ab + mid;
}

// Covariance of the biased sample autocovariances c_h, c_k (lags in samples) of a
// Gaussian stationary process with gamma(m) = sum_i s2_i phi_i^|m| + w delta_m
// (GM terms sampled as AR(1), white variance w): Bartlett's (1946) formula,
//   Cov(c_h, c_k) ~ (N - max(h, k)) / N^2 [S(k - h) + S(k + h)],  S(d) = sum_m gamma(m) gamma(m + d)
// (Box, Jenkins & Reinsel, Time Series Analysis, 4th ed., eq. (2.1.13); the
// fourth-cumulant term vanishes for a Gaussian process). docs/noise.md sec. 2.
Eigen::MatrixXd BartlettAcfCovariance(const std::vector<size_t>& lag, size_t n, const std::vector<double>& s2,
                                      const std::vector<double>& log_phi, double w) {
  auto S = [&](double d) {
    double v = d == 0.0 ? w * w : 0.0;
    for (size_t i = 0; i < s2.size(); ++i) {
      v += 2.0 * w * s2[i] * std::exp(d * log_phi[i]);  // white x GM cross terms
      for (size_t j = 0; j < s2.size(); ++j) v += s2[i] * s2[j] * Ar1ProductSum(log_phi[i], log_phi[j], d);
    }
    return v;
  };
  const Eigen::Index L = static_cast<Eigen::Index>(lag.size());
  const double N = static_cast<double>(n);
  Eigen::MatrixXd C(L, L);
  for (Eigen::Index a = 0; a < L; ++a)
    for (Eigen::Index b = a; b < L; ++b) {
      const double h = static_cast<double>(lag[a]), k = static_cast<double>(lag[b]);
      C(a, b) = C(b, a) = (N - std::max(h, k)) / (N * N) * (S(k - h) + S(k + h));
    }
  return C;
}

ceres::Solver::Options SmallSolverOptions() {
  ceres::Solver::Options o;
  o.linear_solver_type = ceres::DENSE_QR;
  o.max_num_iterations = 200;
  o.function_tolerance = 1e-12;
  o.parameter_tolerance = 1e-12;
  o.gradient_tolerance = 1e-14;
  o.num_threads = 1;
  o.logging_type = ceres::SILENT;
  return o;
}

// Log-spaced GM correlation-time starts: all increasing n-tuples of a grid.
void Combos(int n, int start, int grid, std::vector<int>* cur, std::vector<std::vector<int>>* out) {
  if (static_cast<int>(cur->size()) == n) {
    out->push_back(*cur);
    return;
  }
  for (int i = start; i < grid; ++i) {
    cur->push_back(i);
    Combos(n, i + 1, grid, cur, out);
    cur->pop_back();
  }
}

std::vector<std::vector<double>> TauStarts(int n_gm, double lo, double hi) {
  std::vector<std::vector<double>> starts;
  if (n_gm == 0) {
    starts.emplace_back();
    return starts;
  }
  const int grid = std::max(n_gm + 1, 7);
  std::vector<double> g(grid);
  for (int i = 0; i < grid; ++i) g[i] = lo * std::pow(hi / lo, (i + 0.5) / grid);
  std::vector<std::vector<int>> idx;
  std::vector<int> cur;
  Combos(n_gm, 0, grid, &cur, &idx);
  for (const auto& c : idx) {
    std::vector<double> t;
    for (int i : c) t.push_back(g[i]);
    starts.push_back(t);
  }
  return starts;
}

}  // namespace

double NoiseModel::TermAvar(const NoiseTerm& t, double m, double tau0_s) {
  const double p[2] = {2.0 * std::log(std::max(t.value, 1e-300)), std::log(std::max(t.tau_s, 1e-300))};
  return TermAvarT<double>(t.kind, p, m, tau0_s);
}

double NoiseModel::Avar(double m, double tau0_s) const {
  double s = 0.0;
  for (const NoiseTerm& t : terms) s += TermAvar(t, m, tau0_s);
  return s;
}

double NoiseModel::GaussMarkovAutocovariance(double lag_s) const {
  double s = 0.0;
  for (const NoiseTerm& t : terms)
    if (t.kind == TermKind::kGaussMarkov) s += t.value * t.value * std::exp(-std::fabs(lag_s) / t.tau_s);
  return s;
}

std::vector<NoiseTerm> NoiseModel::GaussMarkovTerms() const {
  std::vector<NoiseTerm> gm;
  for (const NoiseTerm& t : terms)
    if (t.kind == TermKind::kGaussMarkov) gm.push_back(t);
  std::sort(gm.begin(), gm.end(), [](const NoiseTerm& a, const NoiseTerm& b) { return a.tau_s < b.tau_s; });
  return gm;
}

const NoiseTerm* NoiseModel::Find(TermKind k) const {
  for (const NoiseTerm& t : terms)
    if (t.kind == k) return &t;
  return nullptr;
}

bool AllanFitOptions::IsValid(std::string* why) const {
  if (n_gauss_markov < 0 || n_gauss_markov > 4) {
    if (why) *why = "n_gauss_markov must be in [0, 4]";
    return false;
  }
  if (!quantization && !white && !bias_instability && !rate_random_walk && !rate_ramp && n_gauss_markov == 0) {
    if (why) *why = "no noise term selected";
    return false;
  }
  if (huber && !(huber_delta > 0.0)) {
    if (why) *why = "huber_delta must be positive";
    return false;
  }
  return true;
}

Expected<AllanFit> FitAllan(const AllanCurve& curve, const AllanFitOptions& opt) {
  std::string why;
  if (!opt.IsValid(&why)) return Error{ErrorCode::kBadUsage, "", 0, "fit", why};
  std::vector<const AllanPoint*> pts;
  for (const AllanPoint& p : curve.points)
    if (p.avar > 0.0 && std::isfinite(p.avar)) pts.push_back(&p);
  std::vector<LayoutTerm> layout;
  int P = 0;
  auto add = [&](bool on, TermKind k) {
    if (!on) return;
    layout.push_back({k, P});
    P += NumParams(k);
  };
  add(opt.quantization, TermKind::kQuantization);
  add(opt.white, TermKind::kWhite);
  add(opt.bias_instability, TermKind::kBiasInstability);
  add(opt.rate_random_walk, TermKind::kRateRandomWalk);
  add(opt.rate_ramp, TermKind::kRateRamp);
  for (int i = 0; i < opt.n_gauss_markov; ++i) add(true, TermKind::kGaussMarkov);
  if (static_cast<int>(pts.size()) < P + 1)
    return BadInput("", 0, "allan", "too few Allan points (" + std::to_string(pts.size()) + ") for " +
                                        std::to_string(P) + " parameters");
  const double tau0 = 1.0 / curve.rate_hz;
  const double tau_max = pts.back()->tau_s;
  const double gm_lo = opt.gm_tau_min_s > 0.0 ? opt.gm_tau_min_s : 0.25 * tau0;
  const double gm_hi = opt.gm_tau_max_s > 0.0 ? opt.gm_tau_max_s : 4.0 * tau_max;
  double avar_min = pts[0]->avar, avar_max = pts[0]->avar;
  for (const AllanPoint* p : pts) avar_min = std::min(avar_min, p->avar), avar_max = std::max(avar_max, p->avar);

  // Tangent-line start: each term's coefficient is bounded by min_i AVAR_i / shape_i.
  auto c0_of = [&](TermKind k, double tau_c) {
    double c = std::numeric_limits<double>::infinity();
    for (const AllanPoint* p : pts) c = std::min(c, p->avar / ShapeAvar(k, static_cast<double>(p->m), tau0, tau_c));
    return c;
  };
  std::vector<double> lower(P), upper(P);
  for (const LayoutTerm& t : layout) {
    if (t.kind == TermKind::kGaussMarkov) {
      lower[t.offset] = std::log(avar_min) - 35.0;
      upper[t.offset] = std::log(avar_max) + 12.0;
      lower[t.offset + 1] = std::log(gm_lo);
      upper[t.offset + 1] = std::log(gm_hi);
    } else {
      const double c0 = c0_of(t.kind, 1.0);
      lower[t.offset] = std::log(c0) - 35.0;
      upper[t.offset] = std::log(c0) + 3.0;
    }
  }
  std::vector<double> weights(pts.size());
  std::vector<double> slope = EmpiricalAvarSlope(curve);
  for (double& v : slope) v = std::clamp(v, -1.0, 1.0);  // see ComputeAllanDeviation
  auto set_weights = [&](const std::vector<double>& mu_all) {
    size_t j = 0;
    for (size_t i = 0; i < curve.points.size(); ++i) {
      if (!(curve.points[i].avar > 0.0 && std::isfinite(curve.points[i].avar))) continue;
      const double edf = OverlappingAvarEdf(curve.n_samples, curve.points[i].m, NoiseTypeFromAvarSlope(mu_all[i]));
      weights[j++] = std::sqrt(0.5 * edf);
    }
  };
  set_weights(slope);

  auto solve = [&](std::vector<double>* x, ceres::Solver::Summary* sum) -> std::unique_ptr<ceres::Problem> {
    auto problem = std::make_unique<ceres::Problem>();
    for (size_t i = 0; i < pts.size(); ++i) {
      auto* f = new AllanResidual{&layout, static_cast<double>(pts[i]->m), tau0, std::log(pts[i]->avar), weights[i]};
      auto* cf = new ceres::DynamicAutoDiffCostFunction<AllanResidual, 8>(f);
      cf->AddParameterBlock(P);
      cf->SetNumResiduals(1);
      problem->AddResidualBlock(cf, opt.huber ? new ceres::HuberLoss(opt.huber_delta) : nullptr, x->data());
    }
    for (int j = 0; j < P; ++j) {
      problem->SetParameterLowerBound(x->data(), j, lower[j]);
      problem->SetParameterUpperBound(x->data(), j, upper[j]);
    }
    ceres::Solve(SmallSolverOptions(), problem.get(), sum);
    return problem;
  };

  const auto starts = TauStarts(opt.n_gauss_markov, std::max(gm_lo, 2.0 * tau0), std::min(gm_hi, 0.5 * tau_max));
  std::vector<double> best;
  ceres::Solver::Summary best_sum;
  double best_cost = std::numeric_limits<double>::infinity();
  for (const auto& taus : starts) {
    // Linear start: for fixed tau_c the model is linear in the squared
    // coefficients; relative-error least squares with an active set keeps
    // them non-negative (terms driven negative start near their lower bound).
    const int nt = static_cast<int>(layout.size());
    Eigen::MatrixXd F(static_cast<Eigen::Index>(pts.size()), nt);
    {
      size_t g = 0;
      for (int k = 0; k < nt; ++k) {
        const double tc = layout[k].kind == TermKind::kGaussMarkov ? taus[g++] : 1.0;
        for (size_t i = 0; i < pts.size(); ++i)
          F(static_cast<Eigen::Index>(i), k) =
              ShapeAvar(layout[k].kind, static_cast<double>(pts[i]->m), tau0, tc) / pts[i]->avar * weights[i];
      }
    }
    Eigen::VectorXd rhs(static_cast<Eigen::Index>(pts.size()));
    for (size_t i = 0; i < pts.size(); ++i) rhs[static_cast<Eigen::Index>(i)] = weights[i];
    std::vector<bool> active(nt, true);
    Eigen::VectorXd coef = Eigen::VectorXd::Zero(nt);
    for (int pass = 0; pass < nt; ++pass) {
      std::vector<int> cols;
      for (int k = 0; k < nt; ++k)
        if (active[k]) cols.push_back(k);
      if (cols.empty()) break;
      Eigen::MatrixXd Fa(F.rows(), static_cast<Eigen::Index>(cols.size()));
      for (size_t k = 0; k < cols.size(); ++k) Fa.col(static_cast<Eigen::Index>(k)) = F.col(cols[k]);
      const Eigen::VectorXd ca = Fa.colPivHouseholderQr().solve(rhs);
      coef.setZero();
      int worst = -1;
      double worst_v = 0.0;
      for (size_t k = 0; k < cols.size(); ++k) {
        coef[cols[k]] = ca[static_cast<Eigen::Index>(k)];
        if (ca[static_cast<Eigen::Index>(k)] < worst_v) worst_v = ca[static_cast<Eigen::Index>(k)], worst = cols[k];
      }
      if (worst < 0) break;
      active[worst] = false;
    }
    std::vector<double> x(P);
    {
      size_t g = 0;
      for (const LayoutTerm& t : layout) {
        const double tc = t.kind == TermKind::kGaussMarkov ? taus[g++] : 1.0;
        const int k = static_cast<int>(&t - layout.data());
        const double c = coef[k] > 0.0 ? coef[k] : 1e-6 * c0_of(t.kind, tc);
        x[t.offset] = std::clamp(std::log(c), lower[t.offset] + 1e-6, upper[t.offset] - 1e-6);
        if (t.kind == TermKind::kGaussMarkov) x[t.offset + 1] = std::log(tc);
      }
    }
    ceres::Solver::Summary sum;
    solve(&x, &sum);
    if (sum.IsSolutionUsable() && sum.final_cost < best_cost) {
      best_cost = sum.final_cost;
      best = x;
      best_sum = sum;
    }
  }
  if (best.empty()) return Error{ErrorCode::kNumerical, "", 0, "allan fit", "no start converged"};

  auto model_of = [&](const std::vector<double>& x) {
    NoiseModel m;
    for (const LayoutTerm& t : layout) {
      NoiseTerm nt;
      nt.kind = t.kind;
      nt.value = std::exp(0.5 * x[t.offset]);
      if (t.kind == TermKind::kGaussMarkov) nt.tau_s = std::exp(x[t.offset + 1]);
      m.terms.push_back(nt);
    }
    return m;
  };
  auto model_slope = [&](const NoiseModel& m) {
    std::vector<double> mu(curve.points.size());
    for (size_t i = 0; i < curve.points.size(); ++i) {
      const double mm = static_cast<double>(curve.points[i].m);
      const double a = m.Avar(mm * 0.97, tau0), b = m.Avar(mm * 1.03, tau0);
      mu[i] = std::log(b / a) / std::log(1.03 / 0.97);
    }
    return mu;
  };
  std::unique_ptr<ceres::Problem> problem;
  for (int it = 0; it < opt.edf_refinements; ++it) {
    set_weights(model_slope(model_of(best)));
    problem = solve(&best, &best_sum);
  }
  if (!problem) {  // no refinement: rebuild at the solution for the covariance
    ceres::Solver::Summary s2;
    problem = solve(&best, &s2);
    best_sum = s2;
  }

  AllanFit fit;
  fit.model = model_of(best);
  // chi2 with the squared loss, whatever loss was used for the fit.
  double chi2 = 0.0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const double r = (std::log(fit.model.Avar(static_cast<double>(pts[i]->m), tau0)) - std::log(pts[i]->avar)) * weights[i];
    chi2 += r * r;
  }
  const int dof = std::max(1, static_cast<int>(pts.size()) - P);
  std::vector<bool> fixed(P, false);
  for (int j = 0; j < P; ++j) fixed[j] = best[j] < lower[j] + 1e-3 || best[j] > upper[j] - 1e-3;
  // Neighbouring Allan points are strongly correlated: inflate by the number
  // of points per octave (about one independent point per octave).
  const double octaves = std::max(1.0, std::log2(pts.back()->tau_s / pts.front()->tau_s));
  const double corr_inflation = std::max(1.0, static_cast<double>(pts.size()) / octaves);
  const Eigen::MatrixXd cov =
      ParameterCovariance(problem.get(), best.data(), P, fixed, std::max(1.0, chi2 / dof) * corr_inflation);
  for (size_t k = 0; k < layout.size(); ++k) {
    const LayoutTerm& t = layout[k];
    NoiseTerm& nt = fit.model.terms[k];
    nt.value_sd = nt.value * 0.5 * std::sqrt(std::max(0.0, cov(t.offset, t.offset)));
    nt.at_bound = fixed[t.offset];
    if (t.kind == TermKind::kGaussMarkov) {
      nt.tau_sd_s = nt.tau_s * std::sqrt(std::max(0.0, cov(t.offset + 1, t.offset + 1)));
      nt.at_bound = nt.at_bound || fixed[t.offset + 1];
    }
  }
  // Sort GM terms by correlation time (the fit's ordering is arbitrary).
  std::stable_sort(fit.model.terms.begin(), fit.model.terms.end(), [](const NoiseTerm& a, const NoiseTerm& b) {
    if (a.kind != b.kind) return static_cast<int>(a.kind) < static_cast<int>(b.kind);
    return a.tau_s < b.tau_s;
  });
  fit.summary.converged = best_sum.termination_type == ceres::CONVERGENCE;
  fit.summary.message = best_sum.message;
  fit.summary.cost = 0.5 * chi2;
  fit.summary.chi2_per_dof = chi2 / dof;
  fit.summary.n_points = static_cast<int>(pts.size());
  fit.summary.n_parameters = P;
  fit.summary.n_starts = static_cast<int>(starts.size());
  fit.model_slope = model_slope(fit.model);
  for (const AllanPoint& p : curve.points) fit.model_avar.push_back(fit.model.Avar(static_cast<double>(p.m), tau0));
  return fit;
}

Expected<Autocovariance> ComputeAutocovariance(const double* y, size_t n, double rate_hz, size_t max_lag,
                                               int points_per_octave) {
  if (n < 16) return BadInput("", 0, "samples", "need at least 16 samples for an autocovariance");
  if (!(rate_hz > 0.0)) return Error{ErrorCode::kBadUsage, "", 0, "rate_hz", "sample rate must be positive"};
  if (points_per_octave < 1) return Error{ErrorCode::kBadUsage, "", 0, "points_per_octave", "must be >= 1"};
  max_lag = std::min(max_lag, n / 2);
  Eigen::Map<const Eigen::VectorXd> v(y, static_cast<Eigen::Index>(n));
  const double mean = v.mean();
  const Eigen::VectorXd c = v.array() - mean;
  Autocovariance a;
  a.rate_hz = rate_hz;
  a.n_samples = n;
  a.variance = c.squaredNorm() / static_cast<double>(n);
  const Eigen::Index N = static_cast<Eigen::Index>(n);
  for (int j = 0;; ++j) {
    const double lf = std::round(std::pow(2.0, static_cast<double>(j) / points_per_octave));
    if (lf > static_cast<double>(max_lag)) break;
    const size_t l = static_cast<size_t>(lf);
    if (!a.lag.empty() && a.lag.back() == l) continue;
    const Eigen::Index L = static_cast<Eigen::Index>(l);
    a.lag.push_back(l);
    a.lag_s.push_back(static_cast<double>(l) / rate_hz);
    a.value.push_back(c.head(N - L).dot(c.tail(N - L)) / static_cast<double>(n));
  }
  return a;
}

Expected<AcfFit> FitAutocovariance(const Autocovariance& acf, const AcfFitOptions& opt, const NoiseModel* init) {
  if (opt.n_gauss_markov < 1 || opt.n_gauss_markov > 4)
    return Error{ErrorCode::kBadUsage, "", 0, "n_gauss_markov", "must be in [1, 4]"};
  const int n_gm = opt.n_gauss_markov;
  std::vector<LayoutTerm> layout;
  for (int i = 0; i < n_gm; ++i) layout.push_back({TermKind::kGaussMarkov, 2 * i});
  const int P = 2 * n_gm + (opt.constant_offset ? 1 : 0);
  if (static_cast<int>(acf.lag.size()) < P + 2) return BadInput("", 0, "acf", "too few lags for the fit");
  const double tau0 = 1.0 / acf.rate_hz;
  const double inv_se = std::sqrt(static_cast<double>(acf.n_samples)) / acf.variance;
  const double lag_max = acf.lag_s.back();
  std::vector<double> lower(P), upper(P);
  for (int i = 0; i < n_gm; ++i) {
    lower[2 * i] = std::log(acf.variance) - 30.0;
    upper[2 * i] = std::log(acf.variance) + 3.0;
    lower[2 * i + 1] = std::log(0.25 * tau0);
    upper[2 * i + 1] = std::log(4.0 * lag_max);
  }
  std::vector<std::vector<double>> starts;
  const auto init_gm = init ? init->GaussMarkovTerms() : std::vector<NoiseTerm>{};
  if (static_cast<int>(init_gm.size()) == n_gm) {
    std::vector<double> t;
    for (const NoiseTerm& g : init_gm) t.push_back(std::clamp(g.tau_s, 0.3 * tau0, 3.0 * lag_max));
    starts.push_back(t);
  }
  for (const auto& s : TauStarts(n_gm, tau0, lag_max)) starts.push_back(s);
  double best_cost = std::numeric_limits<double>::infinity();
  std::vector<double> best;
  ceres::Solver::Summary best_sum;
  for (size_t si = 0; si < starts.size(); ++si) {
    std::vector<double> x(P, 0.0);
    for (int i = 0; i < n_gm; ++i) {
      const double tc = starts[si][i];
      // sigma^2 start: the autocovariance near lag tau_c, times e.
      size_t k = 0;
      while (k + 1 < acf.lag_s.size() && acf.lag_s[k] < tc) ++k;
      const double s2 = std::max(std::fabs(acf.value[k]) * 2.718, 1e-6 * acf.variance) / n_gm;
      x[2 * i] = std::clamp(std::log(s2), lower[2 * i] + 1e-6, upper[2 * i] - 1e-6);
      x[2 * i + 1] = std::log(tc);
    }
    auto problem = std::make_unique<ceres::Problem>();
    for (size_t k = 0; k < acf.lag.size(); ++k) {
      auto* f = new AcfResidual{&layout, opt.constant_offset, 2 * n_gm, acf.lag_s[k], acf.value[k], inv_se};
      auto* cf = new ceres::DynamicAutoDiffCostFunction<AcfResidual, 8>(f);
      cf->AddParameterBlock(P);
      cf->SetNumResiduals(1);
      problem->AddResidualBlock(cf, opt.huber ? new ceres::HuberLoss(opt.huber_delta) : nullptr, x.data());
    }
    for (int j = 0; j < 2 * n_gm; ++j) {
      problem->SetParameterLowerBound(x.data(), j, lower[j]);
      problem->SetParameterUpperBound(x.data(), j, upper[j]);
    }
    ceres::Solver::Summary sum;
    ceres::Solve(SmallSolverOptions(), problem.get(), &sum);
    if (sum.IsSolutionUsable() && sum.final_cost < best_cost) {
      best_cost = sum.final_cost;
      best = x;
      best_sum = sum;
    }
  }
  if (best.empty()) return Error{ErrorCode::kNumerical, "", 0, "acf fit", "no start converged"};
  AcfFit fit;
  for (int i = 0; i < n_gm; ++i) {
    NoiseTerm t;
    t.kind = TermKind::kGaussMarkov;
    t.value = std::exp(0.5 * best[2 * i]);
    t.tau_s = std::exp(best[2 * i + 1]);
    fit.model.terms.push_back(t);
  }
  fit.offset = opt.constant_offset ? best[2 * n_gm] : 0.0;
  double chi2 = 0.0;
  for (size_t k = 0; k < acf.lag.size(); ++k) {
    const double mv = fit.model.GaussMarkovAutocovariance(acf.lag_s[k]) + fit.offset;
    fit.model_value.push_back(mv);
    const double r = (mv - acf.value[k]) * inv_se;
    chi2 += r * r;
  }
  const int dof = std::max(1, static_cast<int>(acf.lag.size()) - P);
  std::vector<bool> fixed(P, false);
  for (int j = 0; j < 2 * n_gm; ++j) fixed[j] = best[j] < lower[j] + 1e-3 || best[j] > upper[j] - 1e-3;
  {
    // Parameter covariance of the least-squares estimate, sandwich form
    // (docs/noise.md sec. 2): the sample autocovariances at different lags are
    // strongly correlated (for tau_c >> tau0 neighbouring lags are nearly the
    // same number), so (J^T J)^-1 chi2/dof is wrong by orders of magnitude. With
    // uniform weights, Cov(x) = (D^T D)^-1 D^T C D (D^T D)^-1, D = dR/dx at the
    // solution, C = Bartlett covariance of the sample ACF at the fitted model.
    // Everything is scaled by R(0) so that D is well conditioned (x: ln sigma^2,
    // ln tau_c, c / R(0)).
    const double r0 = acf.variance;
    const Eigen::Index L = static_cast<Eigen::Index>(acf.lag.size());
    std::vector<int> free_idx;
    for (int j = 0; j < P; ++j)
      if (!fixed[j]) free_idx.push_back(j);
    Eigen::MatrixXd D(L, static_cast<Eigen::Index>(free_idx.size()));
    for (Eigen::Index k = 0; k < L; ++k)
      for (size_t f = 0; f < free_idx.size(); ++f) {
        const int j = free_idx[f];
        double d = 1.0;  // dR/d(c / R(0)) / R(0)
        if (j < 2 * n_gm) {
          const int i = j / 2;  // GM term i: x[2 i] = ln sigma^2, x[2 i + 1] = ln tau_c
          const double s2 = std::exp(best[2 * i]) / r0, tc = std::exp(best[2 * i + 1]);
          const double e = s2 * std::exp(-acf.lag_s[static_cast<size_t>(k)] / tc);
          d = (j % 2 == 0) ? e : e * acf.lag_s[static_cast<size_t>(k)] / tc;  // d/d ln sigma^2, d/d ln tau_c
        }
        D(k, static_cast<Eigen::Index>(f)) = d;
      }
    std::vector<double> s2, log_phi;
    double gm_sum = 0.0;
    for (int i = 0; i < n_gm; ++i) {
      s2.push_back(std::exp(best[2 * i]) / r0);
      log_phi.push_back(-tau0 / std::exp(best[2 * i + 1]));
      gm_sum += s2.back();
    }
    // White (and any other lag-0-only) variance: what the GM terms and c leave of R(0).
    const double w = std::max(0.0, 1.0 - gm_sum - fit.offset / r0);
    const Eigen::MatrixXd C = BartlettAcfCovariance(acf.lag, acf.n_samples, s2, log_phi, w);
    std::vector<double> var(P, kNaN);
    if (!free_idx.empty()) {
      Eigen::JacobiSVD<Eigen::MatrixXd> svd(D, Eigen::ComputeThinU | Eigen::ComputeThinV);
      const Eigen::VectorXd sv = svd.singularValues();
      const Eigen::MatrixXd& V = svd.matrixV();
      // Directions the lags do not determine (relative singular value < 1e-8):
      // every parameter with a share in them gets no sigma (unavailable, not tiny).
      std::vector<bool> undetermined(free_idx.size(), false);
      Eigen::VectorXd sinv = Eigen::VectorXd::Zero(sv.size());
      for (Eigen::Index i = 0; i < sv.size(); ++i) {
        if (sv[i] > 1e-8 * sv[0]) {
          sinv[i] = 1.0 / sv[i];
        } else {
          for (Eigen::Index f = 0; f < V.rows(); ++f)
            if (std::fabs(V(f, i)) > 1e-3) undetermined[static_cast<size_t>(f)] = true;
        }
      }
      const Eigen::MatrixXd A = V * sinv.asDiagonal() * svd.matrixU().transpose();  // (D^T D)^-1 D^T
      const Eigen::MatrixXd cov = A * C * A.transpose();
      for (size_t f = 0; f < free_idx.size(); ++f)
        if (!undetermined[f]) var[free_idx[f]] = cov(static_cast<Eigen::Index>(f), static_cast<Eigen::Index>(f));
    }
    bool any_unavailable = false;
    for (int i = 0; i < n_gm; ++i) {
      NoiseTerm& t = fit.model.terms[i];
      // NaN: unavailable (parameter on a bound or not determined by the lags).
      t.value_sd = t.value * 0.5 * std::sqrt(var[2 * i]);
      t.tau_sd_s = t.tau_s * std::sqrt(var[2 * i + 1]);
      t.at_bound = fixed[2 * i] || fixed[2 * i + 1];
      any_unavailable = any_unavailable || !std::isfinite(t.value_sd) || !std::isfinite(t.tau_sd_s);
      // Bartlett is a large-N result: it needs many correlation times in the record.
      const double n_corr = static_cast<double>(acf.n_samples) * tau0 / t.tau_s;
      if (n_corr < 50.0) {
        char buf[200];
        std::snprintf(buf, sizeof buf,
                      "GM term tau_c %.4g s: only %.0f correlation times in the record, the Bartlett sigmas are "
                      "optimistic",
                      t.tau_s, n_corr);
        fit.notes.emplace_back(buf);
      }
    }
    if (opt.constant_offset) fit.offset_sd = r0 * std::sqrt(var[2 * n_gm]);
    fit.notes.emplace_back(
        "sigmas: sandwich (D^T D)^-1 D^T C D (D^T D)^-1 with C the Bartlett (1946) covariance of the sample "
        "autocovariances at the fitted model (Gaussian process, mean removal and Huber loss not modelled)");
    if (any_unavailable)
      fit.notes.emplace_back("some sigmas unavailable (null): parameter on a bound or not determined by the lags");
  }
  std::sort(fit.model.terms.begin(), fit.model.terms.end(),
            [](const NoiseTerm& a, const NoiseTerm& b) { return a.tau_s < b.tau_s; });
  fit.summary.converged = best_sum.termination_type == ceres::CONVERGENCE;
  fit.summary.message = best_sum.message;
  fit.summary.cost = 0.5 * chi2;
  fit.summary.chi2_per_dof = chi2 / dof;
  fit.summary.n_points = static_cast<int>(acf.lag.size());
  fit.summary.n_parameters = P;
  fit.summary.n_starts = static_cast<int>(starts.size());
  return fit;
}

OutlierReport ReplaceOutliersMad(std::vector<double>* y, double k_sigma) {
  OutlierReport rep;
  const size_t n = y->size();
  if (n < 3) return rep;
  std::vector<double> tmp(*y);
  auto median_of = [](std::vector<double>& v) {
    const size_t h = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h), v.end());
    return v[h];
  };
  rep.median = median_of(tmp);
  for (size_t i = 0; i < n; ++i) tmp[i] = std::fabs((*y)[i] - rep.median);
  rep.robust_sigma = 1.4826 * median_of(tmp);  // MAD -> sigma for Gaussian data
  rep.threshold = k_sigma * rep.robust_sigma;
  if (!(rep.robust_sigma > 0.0)) return rep;
  std::vector<uint8_t> bad(n, 0);
  for (size_t i = 0; i < n; ++i)
    if (std::fabs((*y)[i] - rep.median) > rep.threshold) bad[i] = 1, ++rep.n_replaced;
  if (rep.n_replaced == 0 || rep.n_replaced == n) return rep;
  // Linear interpolation across each run of bad samples.
  size_t i = 0;
  while (i < n) {
    if (!bad[i]) {
      ++i;
      continue;
    }
    size_t j = i;
    while (j < n && bad[j]) ++j;
    const bool has_l = i > 0, has_r = j < n;
    const double yl = has_l ? (*y)[i - 1] : (*y)[j];
    const double yr = has_r ? (*y)[j] : yl;
    for (size_t k = i; k < j; ++k) {
      const double w = static_cast<double>(k - i + 1) / static_cast<double>(j - i + 1);
      (*y)[k] = has_l && has_r ? yl + w * (yr - yl) : yl;
    }
    i = j;
  }
  return rep;
}

// --------------------------------------------------------------------------
// Units at the edge (docs/noise.md sec. 3).

namespace {

nlohmann::json Val(double v, double sd) { return {{"value", v}, {"sigma", sd}}; }

}  // namespace

nlohmann::json NoiseModelToJson(const NoiseModel& m, SensorKind kind, double rate_hz) {
  const bool gyro = kind == SensorKind::kGyro;
  const double dt = 1.0 / rate_hz;
  nlohmann::json terms = nlohmann::json::array();
  for (const NoiseTerm& t : m.terms) {
    nlohmann::json j;
    j["kind"] = ToString(t.kind);
    j["at_bound"] = t.at_bound;
    const double v = t.value, s = t.value_sd;
    switch (t.kind) {
      case TermKind::kQuantization:
        if (gyro) {
          j["Q_rad"] = Val(v, s);
          j["Q_arcsec"] = Val(v / kArcsecToRad, s / kArcsecToRad);
        } else {
          j["Q_m_per_s"] = Val(v, s);
        }
        j["conversion"] = gyro ? "AVAR = 3 Q^2 / tau^2; Q_arcsec = Q_rad / (pi/648000); uniform angle step S: Q = S / sqrt(12)"
                               : "AVAR = 3 Q^2 / tau^2; uniform velocity step S: Q = S / sqrt(12)";
        break;
      case TermKind::kWhite:
        if (gyro) {
          j["N_rad_per_sqrt_s"] = Val(v, s);
          j["psd_rad2_per_s"] = Val(v * v, 2.0 * v * s);
          j["arw_deg_per_sqrt_h"] = Val(v * kRadToDeg * 60.0, s * kRadToDeg * 60.0);
          j["rate_noise_density_deg_per_s_per_sqrt_hz"] = Val(v * kRadToDeg, s * kRadToDeg);
          j["per_sample_sigma_rad_per_s"] = Val(v / std::sqrt(dt), s / std::sqrt(dt));
          j["conversion"] =
              "AVAR = N^2 / tau; filter white-rate PSD q = N^2 (rad^2/s); ARW [deg/sqrt(h)] = N [rad/sqrt(s)] * 180/pi * 60; "
              "density [deg/s/sqrt(Hz)] = N * 180/pi (= ARW / 60); per-sample sigma = N / sqrt(dt)";
        } else {
          j["N_m_per_s_per_sqrt_s"] = Val(v, s);
          j["psd_m2_per_s3"] = Val(v * v, 2.0 * v * s);
          j["vrw_ug_per_sqrt_hz"] = Val(v / kUgToMps2, s / kUgToMps2);
          j["vrw_m_per_s_per_sqrt_h"] = Val(v * 60.0, s * 60.0);
          j["per_sample_sigma_m_per_s2"] = Val(v / std::sqrt(dt), s / std::sqrt(dt));
          j["conversion"] =
              "AVAR = N^2 / tau; filter white-acceleration PSD q = N^2 (m^2/s^3); VRW [ug/sqrt(Hz)] = N [m/s^2/sqrt(Hz)] / "
              "(1e-6 * 9.80665); VRW [m/s/sqrt(h)] = N * 60; per-sample sigma = N / sqrt(dt)";
        }
        break;
      case TermKind::kBiasInstability:
        if (gyro) {
          j["B_rad_per_s"] = Val(v, s);
          j["B_deg_per_h"] = Val(v / kDegPerHToRadPerS, s / kDegPerHToRadPerS);
        } else {
          j["B_m_per_s2"] = Val(v, s);
          j["B_ug"] = Val(v / kUgToMps2, s / kUgToMps2);
        }
        j["adev_floor"] = v * std::sqrt(kBiasInstabilityFactor);
        j["conversion"] = "AVAR plateau = (2 ln 2 / pi) B^2, i.e. ADEV floor = 0.664 B (IEEE Std 952 C.1); not a filter state";
        break;
      case TermKind::kRateRandomWalk:
        if (gyro) {
          j["K_rad_per_s_per_sqrt_s"] = Val(v, s);
          j["rrw_deg_per_h_per_sqrt_h"] = Val(v / kDegPerHToRadPerS * 60.0, s / kDegPerHToRadPerS * 60.0);
          j["psd_rad2_per_s3"] = Val(v * v, 2.0 * v * s);
          j["conversion"] = "AVAR = K^2 tau / 3; filter bias random-walk PSD q = K^2 (rad^2/s^3); RRW [deg/h/sqrt(h)] = K * 3600*180/pi * 60";
        } else {
          j["K_m_per_s2_per_sqrt_s"] = Val(v, s);
          j["rrw_ug_per_sqrt_h"] = Val(v / kUgToMps2 * 60.0, s / kUgToMps2 * 60.0);
          j["psd_m2_per_s5"] = Val(v * v, 2.0 * v * s);
          j["conversion"] = "AVAR = K^2 tau / 3; filter bias random-walk PSD q = K^2 (m^2/s^5); [ug/sqrt(h)] = K / (1e-6 g0) * 60";
        }
        break;
      case TermKind::kRateRamp:
        if (gyro) {
          j["R_rad_per_s2"] = Val(v, s);
          j["R_deg_per_h2"] = Val(v / kDegPerHToRadPerS * 3600.0, s / kDegPerHToRadPerS * 3600.0);
        } else {
          j["R_m_per_s3"] = Val(v, s);
          j["R_ug_per_h"] = Val(v / kUgToMps2 * 3600.0, s / kUgToMps2 * 3600.0);
        }
        j["conversion"] = "AVAR = R^2 tau^2 / 2";
        break;
      case TermKind::kGaussMarkov: {
        const double q = 2.0 * v * v / t.tau_s;
        const double phi = std::exp(-dt / t.tau_s);
        if (gyro) {
          j["sigma_rad_per_s"] = Val(v, s);
          j["sigma_deg_per_h"] = Val(v / kDegPerHToRadPerS, s / kDegPerHToRadPerS);
          j["driving_psd_rad2_per_s3"] = q;
        } else {
          j["sigma_m_per_s2"] = Val(v, s);
          j["sigma_ug"] = Val(v / kUgToMps2, s / kUgToMps2);
          j["driving_psd_m2_per_s5"] = q;
        }
        j["tau_s"] = Val(t.tau_s, t.tau_sd_s);
        j["alpha_per_s"] = 1.0 / t.tau_s;
        j["ar1_phi"] = phi;
        j["ar1_sigma2_w"] = v * v * (1.0 - phi * phi);
        j["long_tau_white_equivalent_N"] = std::sqrt(2.0 * v * v * t.tau_s);
        j["conversion"] =
            "Eq. (9): dx/dt = -alpha x + sigma sqrt(2 alpha) xi, alpha = 1/tau; driving PSD q = 2 sigma^2 alpha; "
            "discrete: x_k = phi x_{k-1} + w_k, phi = exp(-dt/tau), Var(w) = sigma^2 (1 - phi^2) "
            "(GMWM AR1: tau = -dt / ln phi, sigma = sqrt(SIGMA2 / (1 - phi^2)))";
        break;
      }
    }
    terms.push_back(j);
  }
  return terms;
}

std::vector<Prior> MakePriors(SensorKind kind, const std::string& axis, const NoiseModel& gm_model,
                              const NoiseModel* ieee_model) {
  const bool gyro = kind == SensorKind::kGyro;
  const std::string p = std::string(ToString(kind)) + "." + axis + ".";
  std::vector<Prior> out;
  auto add = [&](const std::string& q, const std::string& unit, double v, double s) {
    out.push_back(Prior{p + q, unit, v, s, "allan"});
  };
  const auto gm = gm_model.GaussMarkovTerms();
  if (!gm.empty()) {
    const NoiseTerm& d = gm.back();  // the slowest GM term is the filter's drift / bias state
    const std::string base = gyro ? "drift" : "bias";
    add(base + "_tau_s", "s", d.tau_s, d.tau_sd_s);
    if (gyro) {
      add(base + "_sigma_rad_per_s", "rad/s", d.value, d.value_sd);
      add(base + "_sigma_deg_per_h", "deg/h", d.value / kDegPerHToRadPerS, d.value_sd / kDegPerHToRadPerS);
    } else {
      add(base + "_sigma_m_per_s2", "m/s^2", d.value, d.value_sd);
      add(base + "_sigma_ug", "ug", d.value / kUgToMps2, d.value_sd / kUgToMps2);
    }
    for (size_t i = 0; i + 1 < gm.size(); ++i) {  // faster GM terms, if any
      const std::string g = "gm" + std::to_string(i + 1) + "_";
      add(g + "tau_s", "s", gm[i].tau_s, gm[i].tau_sd_s);
      add(g + (gyro ? "sigma_rad_per_s" : "sigma_m_per_s2"), gyro ? "rad/s" : "m/s^2", gm[i].value, gm[i].value_sd);
    }
  }
  if (const NoiseTerm* w = gm_model.Find(TermKind::kWhite)) {
    const double v = w->value, s = w->value_sd;
    if (gyro) {
      add("arw_psd_rad2_per_s", "rad^2/s", v * v, 2.0 * v * s);
      add("arw_deg_per_sqrt_h", "deg/sqrt(h)", v * kRadToDeg * 60.0, s * kRadToDeg * 60.0);
    } else {
      add("vrw_psd_m2_per_s3", "m^2/s^3", v * v, 2.0 * v * s);
      add("vrw_ug_per_sqrt_hz", "ug/sqrt(Hz)", v / kUgToMps2, s / kUgToMps2);
      add("vrw_m_per_s_per_sqrt_h", "m/s/sqrt(h)", v * 60.0, s * 60.0);
    }
  }
  if (ieee_model) {
    if (const NoiseTerm* b = ieee_model->Find(TermKind::kBiasInstability); b && !b->at_bound) {
      if (gyro) add("bias_instability_deg_per_h", "deg/h", b->value / kDegPerHToRadPerS, b->value_sd / kDegPerHToRadPerS);
      else add("bias_instability_ug", "ug", b->value / kUgToMps2, b->value_sd / kUgToMps2);
    }
    if (const NoiseTerm* k = ieee_model->Find(TermKind::kRateRandomWalk); k && !k->at_bound) {
      if (gyro) add("rrw_psd_rad2_per_s3", "rad^2/s^3", k->value * k->value, 2.0 * k->value * k->value_sd);
      else add("rrw_psd_m2_per_s5", "m^2/s^5", k->value * k->value, 2.0 * k->value * k->value_sd);
    }
    if (const NoiseTerm* q = ieee_model->Find(TermKind::kQuantization); q && !q->at_bound) {
      if (gyro) add("quantization_arcsec", "arcsec", q->value / kArcsecToRad, q->value_sd / kArcsecToRad);
      else add("quantization_m_per_s", "m/s", q->value, q->value_sd);
    }
  }
  return out;
}

nlohmann::json PriorsToJson(const std::vector<Prior>& priors) {
  nlohmann::json arr = nlohmann::json::array();
  for (const Prior& p : priors)
    arr.push_back({{"name", p.name}, {"unit", p.unit}, {"value", p.value}, {"sigma", p.sigma}, {"source", p.source}});
  return {{"format", "sinsid-noise-priors"}, {"version", 1}, {"priors", arr}};
}

}  // namespace sinsid::noise
