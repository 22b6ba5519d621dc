#pragma once
// In-motion heading search (ReplayConfig::heading_search, docs/replay.md
// "Heading search"): a Gaussian-sum bank of navigation filters, one per
// heading hypothesis, weighted by their GNSS innovation likelihoods.
//
// Why a bank: the navigation filter's attitude error is a small angle
// (R_n_b_true = Exp(phi) R_n_b). From a course that is not the heading
// (mounting yaw the drive does not declare, a car reversing, an aircraft's
// crab) the error can be anything up to 180 deg, far outside that model.
// The in-motion attitude fixes the specific force exactly, f_n = R_n_b f_b;
// every R' = Rot(f_n, alpha) R_n_b keeps it. So the unknown part is one angle
// about f_n (about Up when the vehicle does not accelerate hard), and n
// hypotheses alpha_i = 2 pi i / n, each with a heading 1-sigma of pi / n, put
// one filter within its small-angle range of the truth. Each filter runs its
// own mechanization and error state on the same IMU increments and GNSS fixes
// (no gate: a wrong hypothesis must pay for its innovations, not skip them),
// and its weight is multiplied by N(nu; 0, S) of every applied fix:
//   ln w_i += -1/2 (nu' S^-1 nu + ln det S)   (position and velocity)
// (Gaussian-sum filter: Alspach & Sorenson 1972; the same idea as the yaw
// estimator of PX4's EKF-GSF, here with the full navigation filter per model).
#include <cmath>
#include <vector>

#include "sinsid/earth/earth.hpp"
#include "sinsid/filter/eskf.hpp"
#include "sinsid/ins/mechanization.hpp"
#include "sinsid/io/drive.hpp"

namespace sinsid::replay::internal {

template <int N>
class HeadingBank {
 public:
  using Kf = filter::EskfT<N>;

  HeadingBank(const earth::Ellipsoid& ell, ins::NavFrame frame) : ell_(ell), frame_(frame) {}

  /// Adds hypothesis i with its initial navigation state, filter config
  /// (P0 included) and prior weight.
  Status Add(const ins::NavState& nav0, const filter::EskfConfig& cfg0, const filter::SensorErrors& s0,
             double prior_weight) {
    Model m{ins::Mechanization(ell_, ins::IntegrationMethod::kFirstOrder, frame_), Kf(ell_), std::log(prior_weight)};
    filter::EskfConfig cfg = cfg0;
    cfg.gnss.action = filter::RobustAction::kNone;
    cfg.gnss.max_consecutive_rejections = 0;
    m.mech.Reset(nav0);
    if (Status s = m.kf.Reset(cfg, nav0, s0); !s) return s;
    models_.push_back(std::move(m));
    return {};
  }

  /// One IMU increment (raw, as the navigation filter gets it).
  void Step(const ins::ImuIncrement& inc) {
    for (auto& m : models_) {
      ins::ImuIncrement x = inc;
      m.kf.corrector().Apply(&x);
      m.mech.Update(x);
      m.kf.Predict(x, m.mech);
    }
  }

  /// One GNSS fix at a navigation epoch: update every model, weigh it.
  void Update(const io::GnssEpoch& fix) {
    for (auto& m : models_) {
      ins::NavState nav = m.mech.state();
      const filter::GnssUpdateReport rep = m.kf.UpdateGnss(fix, &nav);
      for (const filter::UpdateReport* u : {&rep.position, &rep.velocity}) {
        if (u->outcome != filter::UpdateOutcome::kSkipped) m.log_w += -0.5 * (u->d2 + u->log_det_S);
      }
      if (rep.any_applied) m.mech.Reset(nav);
    }
    ++fixes_;
  }

  /// Normalised posterior weights (log-sum-exp).
  [[nodiscard]] std::vector<double> Posterior() const {
    double mx = -INFINITY;
    for (const auto& m : models_) mx = std::max(mx, m.log_w);
    std::vector<double> p(models_.size());
    double sum = 0.0;
    for (size_t i = 0; i < models_.size(); ++i) sum += (p[i] = std::exp(models_[i].log_w - mx));
    for (double& v : p) v /= sum;
    return p;
  }

  [[nodiscard]] int fixes() const { return fixes_; }
  [[nodiscard]] size_t size() const { return models_.size(); }

 private:
  struct Model {
    ins::Mechanization mech;
    Kf kf;
    double log_w;
  };
  earth::Ellipsoid ell_;
  ins::NavFrame frame_;
  std::vector<Model> models_;
  int fixes_ = 0;
};

}  // namespace sinsid::replay::internal
