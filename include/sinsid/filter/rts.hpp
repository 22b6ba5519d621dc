#pragma once
// Rauch-Tung-Striebel fixed-interval smoother for the closed-loop error-state
// filter (docs/error-state.md section 6). The filter records, per covariance
// step k: Phi_k (t_k-1 -> t_k), P_k|k-1, P_k|k, the correction u_k applied at
// t_k and the corrected nominal state. Backward pass (s = smoothed error
// relative to the corrected nominal):
//   C_k = P_k|k Phi_k+1' P_k+1|k^-1,  s_k = C_k (s_k+1 + u_k+1),
//   P_k|N = P_k|k + C_k (P_k+1|N - P_k+1|k) C_k'.
// Memory: 3 N^2 doubles per step (N=15: 5.4 kB; 1 h at 10 Hz ~ 194 MB).
#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "sinsid/core/status.hpp"
#include "sinsid/earth/earth.hpp"
#include "sinsid/ins/mechanization.hpp"

namespace sinsid::filter {

template <int N>
class RtsRecorderT {
 public:
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  struct Step {
    TimeNs t_ns = 0;
    MatN Phi;        ///< transition into this step
    MatN P_pred;     ///< P_k|k-1
    MatN P_post;     ///< P_k|k (after the updates at t_k, == P_pred if none)
    VecN u;          ///< sum of corrections applied at t_k (0 if none)
    ins::NavState nav_post;  ///< nominal state after the corrections
  };

  /// Preallocate `max_steps` (the only allocation); clears.
  void Reserve(size_t max_steps) { steps_.clear(); steps_.reserve(max_steps); overflow_ = 0; }
  void Clear() { steps_.clear(); overflow_ = 0; }
  [[nodiscard]] size_t size() const { return steps_.size(); }
  [[nodiscard]] int64_t overflow() const { return overflow_; }  ///< steps dropped: capacity reached
  [[nodiscard]] const std::vector<Step>& steps() const { return steps_; }

  // Called by EskfT.
  void OnPropagation(TimeNs t_ns, const MatN& Phi, const MatN& P_pred, const ins::NavState& nav) {
    if (steps_.size() == steps_.capacity()) { ++overflow_; full_ = true; return; }
    full_ = false;
    steps_.push_back(Step{t_ns, Phi, P_pred, P_pred, VecN::Zero(), nav});
  }
  void OnUpdate(const VecN& dx, const MatN& P_post, const ins::NavState& nav_post) {
    if (steps_.empty() || full_) return;
    Step& s = steps_.back();
    s.u += dx;
    s.P_post = P_post;
    s.nav_post = nav_post;
  }

  struct Smoothed {
    std::vector<TimeNs> t_ns;
    std::vector<ins::NavState> nav;         ///< smoothed navigation states
    std::vector<VecN> dx;                   ///< smoothed error w.r.t. the filtered (corrected) nominal
    std::vector<VecN> sigma;                ///< sqrt(diag(P_k|N))
  };
  /// Backward pass; error if nothing was recorded, a step overflowed or a
  /// predicted covariance is singular (named by its index).
  Status Smooth(const earth::Ellipsoid& ell, Smoothed* out) const;

 private:
  std::vector<Step> steps_;
  int64_t overflow_ = 0;
  bool full_ = false;
};

extern template class RtsRecorderT<15>;
extern template class RtsRecorderT<21>;
extern template class RtsRecorderT<33>;
extern template class RtsRecorderT<36>;

}  // namespace sinsid::filter
