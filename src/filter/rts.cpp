// RTS backward pass for the closed-loop filter (docs/error-state.md section 6).
#include "sinsid/filter/rts.hpp"

#include <Eigen/Cholesky>

#include "sinsid/filter/eskf.hpp"

namespace sinsid::filter {

template <int N>
Status RtsRecorderT<N>::Smooth(const earth::Ellipsoid& ell, Smoothed* out) const {
  if (steps_.empty()) return Error{ErrorCode::kBadUsage, "", 0, "rts", "nothing recorded"};
  if (overflow_ > 0)
    return Error{ErrorCode::kBadUsage, "", 0, "rts",
                 "recorder capacity exceeded by " + std::to_string(overflow_) + " steps (Reserve more)"};
  const size_t K = steps_.size();
  out->t_ns.resize(K);
  out->nav.resize(K);
  out->dx.resize(K);
  out->sigma.resize(K);
  VecN s = VecN::Zero();               // smoothed error at k+1 w.r.t. its corrected nominal
  MatN Ps = steps_[K - 1].P_post;      // P_k+1|N
  out->t_ns[K - 1] = steps_[K - 1].t_ns;
  out->nav[K - 1] = steps_[K - 1].nav_post;
  out->dx[K - 1] = s;
  out->sigma[K - 1] = Ps.diagonal().cwiseSqrt();
  for (size_t k = K - 1; k-- > 0;) {
    const Step& cur = steps_[k];
    const Step& nxt = steps_[k + 1];
    Eigen::LDLT<MatN> ldlt(nxt.P_pred);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive())
      return Error{ErrorCode::kNumerical, "", static_cast<int64_t>(k + 1), "P_pred", "not positive definite"};
    // C' = P_k+1|k^-1 Phi_k+1 P_k|k
    const MatN Ct = ldlt.solve(nxt.Phi * cur.P_post);
    const MatN C = Ct.transpose();
    s = C * (s + nxt.u);
    Ps = cur.P_post + C * (Ps - nxt.P_pred) * Ct;
    Ps = 0.5 * (Ps + Ps.transpose()).eval();
    out->t_ns[k] = cur.t_ns;
    ins::NavState nav = cur.nav_post;
    EskfT<N>::ApplyNavCorrection(ell, s, &nav);
    out->nav[k] = nav;
    out->dx[k] = s;
    out->sigma[k] = Ps.diagonal().cwiseMax(0.0).cwiseSqrt();
  }
  return {};
}

template class RtsRecorderT<15>;
template class RtsRecorderT<21>;
template class RtsRecorderT<33>;
template class RtsRecorderT<36>;

}  // namespace sinsid::filter
