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
  // The backward pass runs once per replay, not per sample: it works on
  // dynamic-size workspaces allocated once here (one set of N x N kernels to
  // compile instead of four fixed-size ones, which cost ~1 min of build time
  // each under the sanitizers).
  using MatX = Eigen::MatrixXd;
  using VecX = Eigen::VectorXd;
  VecX s = VecX::Zero(N);                // smoothed error at k+1 w.r.t. its corrected nominal
  MatX Ps = steps_[K - 1].P_post;        // P_k+1|N
  MatX Ct(N, N), dP(N, N), tmp(N, N), Pn(N, N);
  VecX su(N);
  Eigen::LDLT<MatX> ldlt(N);
  out->t_ns[K - 1] = steps_[K - 1].t_ns;
  out->nav[K - 1] = steps_[K - 1].nav_post;
  out->dx[K - 1] = VecN::Zero();
  out->sigma[K - 1] = steps_[K - 1].P_post.diagonal().cwiseSqrt();
  for (size_t k = K - 1; k-- > 0;) {
    const Step& cur = steps_[k];
    const Step& nxt = steps_[k + 1];
    ldlt.compute(nxt.P_pred);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive())
      return Error{ErrorCode::kNumerical, "", static_cast<int64_t>(k + 1), "P_pred", "not positive definite"};
    // C' = P_k+1|k^-1 Phi_k+1 P_k|k
    tmp.noalias() = nxt.Phi * cur.P_post;
    Ct = ldlt.solve(tmp);
    su = s + nxt.u;
    s.noalias() = Ct.transpose() * su;
    dP = Ps - nxt.P_pred;
    tmp.noalias() = Ct.transpose() * dP;
    Pn = cur.P_post;
    Pn.noalias() += tmp * Ct;
    Ps = 0.5 * (Pn + Pn.transpose());
    out->t_ns[k] = cur.t_ns;
    ins::NavState nav = cur.nav_post;
    const VecN s_fixed = s;
    EskfT<N>::ApplyNavCorrection(ell, s_fixed, &nav);
    out->nav[k] = nav;
    out->dx[k] = s_fixed;
    out->sigma[k] = Ps.diagonal().cwiseMax(0.0).cwiseSqrt();
  }
  return {};
}

template class RtsRecorderT<15>;
template class RtsRecorderT<21>;
template class RtsRecorderT<33>;
template class RtsRecorderT<36>;

}  // namespace sinsid::filter
