// Identification on simulated truth: the objective, its derivatives, the
// Fisher information, the Ceres and NLopt paths, held parameters, determinism.
#include <cstdio>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <thread>

#include "replay/replay_test_util.hpp"
#include "sinsid/ident/problem.hpp"
#include "sinsid/solvers/solvers.hpp"
#include "sinsid/solvers/identify_io.hpp"

namespace sinsid::ident {
namespace {

constexpr double kTrueGyroZScalePpm = 800.0;

/// 150 s alignment + 3 x 110 s of driving at 100 Hz; gyro z scale factor
/// error of 800 ppm that the factory calibration (zero) does not know.
const sim::SimulationResult& Drive() {
  static const sim::SimulationResult r = [] {
    nlohmann::json j = test::ShortScenarioJson(11, 3, 100.0);
    j["imu"]["gyro"]["calibration"] = {{"scale_factor_ppm", {0.0, 0.0, kTrueGyroZScalePpm}}};
    return test::Simulate(j);
  }();
  return r;
}

DriveCase Case(const replay::ReplayConfig& c) {
  DriveCase d;
  d.name = "sim";
  d.drive = &Drive().drive;
  d.config = c;
  return d;
}

Problem Make(const std::vector<std::string>& names, ObjectiveKind kind, const replay::ReplayConfig& c, int threads = 2) {
  auto p = BindParameters(names, c);
  EXPECT_TRUE(p.ok());
  ObjectiveOptions o;
  o.kind = kind;
  o.threads = threads;
  auto pr = Problem::Create({Case(c)}, *p, o);
  EXPECT_TRUE(pr.ok()) << (pr.ok() ? "" : pr.error().ToString());
  return std::move(*pr);
}

TEST(IdentProblem, LikelihoodResidualsReproduceTheReplayObjective) {
  replay::ReplayConfig c = test::ConfigFor();
  c.filter.gnss.action = filter::RobustAction::kNone;  // every update applied, none inflated
  auto params = BindParameters({"gnss.all.sigma_scale"}, c);
  ASSERT_TRUE(params.ok());
  ObjectiveOptions oo;
  oo.outlier_d2_cap = 0;
  auto pr = Problem::Create({Case(c)}, *params, oo);
  ASSERT_TRUE(pr.ok());
  const Problem& p = *pr;
  const Evaluation e = p.Evaluate(p.StartPoint());
  ASSERT_TRUE(e.ok) << e.error;
  auto r = replay::Replay(Drive().drive, c);
  ASSERT_TRUE(r.ok());
  ASSERT_EQ(r->filter_stats.updates_inflated, 0);
  ASSERT_GT(e.updates_applied, 600);
  ASSERT_EQ(e.updates_rejected, 0);
  // sum r^2 = sum (nu' S^-1 nu + ln det S) + C per applied update.
  const double expected = r->innovation_objective + kLogDetOffset * static_cast<double>(e.updates_applied);
  EXPECT_NEAR(e.objective, expected, 1e-9 * std::abs(expected));
  EXPECT_EQ(e.residuals.size(), p.num_residuals());
}

TEST(IdentProblem, EvaluationsAreBitwiseIndependentOfThreads) {
  const replay::ReplayConfig c = test::ConfigFor();
  Problem p1 = Make({"gyro.z.scale_factor_ppm", "gnss.all.sigma_scale"}, ObjectiveKind::kResidualLeastSquares, c, 1);
  Problem p2 = Make({"gyro.z.scale_factor_ppm", "gnss.all.sigma_scale"}, ObjectiveKind::kResidualLeastSquares, c, 2);
  Eigen::MatrixXd J1, J2;
  ASSERT_TRUE(p1.Jacobian(p1.StartPoint(), 1e-3, &J1).ok());
  ASSERT_TRUE(p2.Jacobian(p2.StartPoint(), 1e-3, &J2).ok());
  ASSERT_EQ(J1.size(), J2.size());
  EXPECT_EQ(0, std::memcmp(J1.data(), J2.data(), sizeof(double) * J1.size()));
  EXPECT_GT(J1.norm(), 0.0);
}

// What the MPI layer does with a task: its config as JSON (plus the non-JSON
// fields), the tasks in another order. The merged evaluations, Jacobian and
// slots must be bit-identical to the plain threaded path.
TEST(IdentProblem, EvaluatorHookGivesBitIdenticalEvaluations) {
  replay::ReplayConfig c = test::ConfigFor();
  const std::vector<std::string> names = {"gyro.z.scale_factor_ppm", "gnss.all.sigma_scale"};
  Problem plain = Make(names, ObjectiveKind::kInnovationLikelihood, c, 2);
  int calls = 0;
  size_t tasks_seen = 0;
  ObjectiveOptions hooked_options = plain.options();
  hooked_options.evaluator = std::make_shared<const DriveEvaluator>(
      [&](const std::vector<DriveTask>& tasks, const ObjectiveOptions& o) {
        ++calls;
        tasks_seen += tasks.size();
        std::vector<DrivePart> parts(tasks.size());
        for (size_t k = tasks.size(); k-- > 0;) {
          DriveTask t = tasks[k];
          auto back = replay::ReplayConfigFromJson(nlohmann::json::parse(replay::ToJson(t.config).dump()), "test");
          EXPECT_TRUE(back.ok());
          back->forced_gate = t.config.forced_gate;
          back->forced_heading_hypothesis = t.config.forced_heading_hypothesis;
          t.config = *back;
          ObjectiveOptions one = o;
          one.threads = 1;
          parts[k] = EvaluateDrive(t, one);
        }
        return parts;
      });
  auto params = BindParameters(names, c);
  ASSERT_TRUE(params.ok());
  auto hp = Problem::Create({Case(c), Case(c)}, *params, hooked_options);
  auto pp = Problem::Create({Case(c), Case(c)}, *params, plain.options());
  ASSERT_TRUE(hp.ok() && pp.ok());
  Eigen::VectorXd u = pp->StartPoint();
  u[0] += 50.0;
  const Evaluation a = pp->Evaluate(u, true), b = hp->Evaluate(u, true);
  ASSERT_TRUE(a.ok && b.ok) << a.error << b.error;
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(tasks_seen, 2u);  // one task per drive
  ASSERT_EQ(a.residuals.size(), b.residuals.size());
  EXPECT_EQ(0, std::memcmp(a.residuals.data(), b.residuals.data(), sizeof(double) * a.residuals.size()));
  EXPECT_EQ(std::memcmp(&a.objective, &b.objective, sizeof(double)), 0);
  EXPECT_EQ(a.innovation_objective, b.innovation_objective);
  EXPECT_EQ(a.updates_applied, b.updates_applied);
  ASSERT_EQ(a.slots.size(), b.slots.size());
  for (size_t k = 0; k < a.slots.size(); ++k) {
    ASSERT_EQ(a.slots[k].present, b.slots[k].present);
    ASSERT_EQ(a.slots[k].nu, b.slots[k].nu);
    ASSERT_EQ(a.slots[k].S, b.slots[k].S);
  }
  // Frozen gates travel with the config; the Jacobian's 2n points too.
  pp->FreezeGate(a);
  hp->FreezeGate(b);
  Eigen::MatrixXd Ja, Jb;
  ASSERT_TRUE(pp->Jacobian(u, 1e-3, &Ja).ok());
  ASSERT_TRUE(hp->Jacobian(u, 1e-3, &Jb).ok());
  ASSERT_EQ(Ja.size(), Jb.size());
  EXPECT_EQ(0, std::memcmp(Ja.data(), Jb.data(), sizeof(double) * Ja.size()));
  EXPECT_EQ(tasks_seen, 2u + 2u * 2u * 2u);  // 2n points x 2 drives
  // A failing part fails its evaluation with the drive's name, as a failed replay does.
  ObjectiveOptions broken = plain.options();
  broken.evaluator = std::make_shared<const DriveEvaluator>(
      [](const std::vector<DriveTask>& tasks, const ObjectiveOptions&) {
        std::vector<DrivePart> parts(tasks.size());
        for (auto& p : parts) p.error = "rank 3 lost";
        return parts;
      });
  auto bp = Problem::Create({Case(c)}, *params, broken);
  ASSERT_TRUE(bp.ok());
  const Evaluation e = bp->Evaluate(u);
  EXPECT_FALSE(e.ok);
  EXPECT_EQ(e.error, "sim: rank 3 lost");
  EXPECT_TRUE(std::isinf(e.objective));
}

TEST(IdentProblem, CentralDifferencesAgreeWithForwardDifferences) {
  const replay::ReplayConfig c = test::ConfigFor();
  Problem p = Make({"gyro.z.scale_factor_ppm"}, ObjectiveKind::kResidualLeastSquares, c);
  const Eigen::VectorXd u = p.StartPoint();
  Eigen::MatrixXd J;
  ASSERT_TRUE(p.Jacobian(u, 1e-2, &J).ok());  // h = 0.01 solver units = 1 ppm
  // Forward difference with a 3x larger step: same slope to first order.
  Eigen::VectorXd u2 = u;
  u2[0] += 3e-2;
  const Evaluation a = p.Evaluate(u), b = p.Evaluate(u2);
  const Eigen::VectorXd fwd = (b.residuals - a.residuals) / 3e-2;
  EXPECT_LT((fwd - J.col(0)).norm(), 0.05 * J.col(0).norm());
}

// Forward differences (issue 16) against central ones, on the replay: the
// Jacobian columns of a GNSS noise scale (log), a scale factor and a turn-on
// bias, and the Fisher-information posterior sigmas built from them. A
// per-drive coordinate leaves the other drive's rows exactly 0. Frozen gate:
// the base point replayed again under it gives the same residuals.
TEST(IdentProblem, ForwardDifferencesAgreeWithCentralOnesAndHalveTheReplays) {
  replay::ReplayConfig c = test::ConfigFor();
  c.filter.gnss.sigma_scale = 1.5;
  const std::vector<std::string> names = {"gnss.all.sigma_scale", "gyro.z.scale_factor_ppm",
                                          "gyro.z.turn_on_bias_deg_per_h"};
  Problem p = Make(names, ObjectiveKind::kInnovationLikelihood, c);
  const Eigen::VectorXd u = p.StartPoint();
  const Evaluation at = p.Evaluate(u, true);
  ASSERT_TRUE(at.ok) << at.error;
  p.FreezeGate(at);
  const Evaluation again = p.Evaluate(u, true);
  EXPECT_EQ(0, std::memcmp(again.residuals.data(), at.residuals.data(), sizeof(double) * at.residuals.size()));
  Eigen::MatrixXd Jc, Jf;
  std::vector<Evaluation> plus_c, minus_c, plus_f;
  Eigen::VectorXd hc, hf;
  const int64_t e0 = p.evaluations();
  ASSERT_TRUE(p.Jacobian(u, 1e-2, &Jc, &plus_c, &minus_c, &hc).ok());
  const int64_t e1 = p.evaluations();
  ASSERT_TRUE(p.ForwardJacobian(u, 1e-2, at, &Jf, &plus_f, &hf).ok());
  const int64_t e2 = p.evaluations();
  EXPECT_EQ(e1 - e0, 6);
  EXPECT_EQ(e2 - e1, 3);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(hf[i], hc[i]) << names[i];  // same step, forward (room above)
    const double rel = (Jf.col(i) - Jc.col(i)).norm() / Jc.col(i).norm();
    RecordProperty("jacobian_rel_diff_" + std::to_string(i), std::to_string(rel));
    EXPECT_LT(rel, 0.05) << names[i];
  }
  const Posterior pc = MakePosterior(p, u, LikelihoodFisherInformation(p, at, plus_c, minus_c, hc), {});
  const Posterior pf = MakePosterior(p, u, LikelihoodFisherInformation(p, at, plus_f, {}, hf), {});
  for (int i = 0; i < 3; ++i) {
    RecordProperty("sigma_ratio_" + std::to_string(i), std::to_string(pf.sigma[i] / pc.sigma[i]));
    EXPECT_NEAR(pf.sigma[i] / pc.sigma[i], 1.0, 0.03) << names[i];
  }
  p.Unfreeze();
  // At the upper bound the step turns backward.
  Eigen::VectorXd ub = u;
  ub[1] = p.UpperBounds()[1];
  const Evaluation at_b = p.Evaluate(ub);
  ASSERT_TRUE(p.ForwardJacobian(ub, 1e-2, at_b, &Jf, nullptr, &hf).ok());
  EXPECT_LT(hf[1], 0.0);
  EXPECT_GT(hf[0], 0.0);

  // Per-drive coordinate over two drives: the other drive's rows stay 0.
  auto bp = BindParameters({"gyro.z.turn_on_bias_deg_per_h:per_drive"}, c);
  ASSERT_TRUE(bp.ok()) << bp.error().ToString();
  ObjectiveOptions oo;
  oo.threads = 2;
  DriveCase second = Case(c);
  second.name = "sim2";
  auto two = Problem::Create({Case(c), second}, *bp, oo);
  ASSERT_TRUE(two.ok()) << two.error().ToString();
  ASSERT_EQ(two->num_parameters(), 2);
  const Eigen::VectorXd u2 = two->StartPoint();
  const Evaluation at2 = two->Evaluate(u2);
  Eigen::MatrixXd J2c, J2f;
  ASSERT_TRUE(two->Jacobian(u2, 1e-2, &J2c).ok());
  ASSERT_TRUE(two->ForwardJacobian(u2, 1e-2, at2, &J2f).ok());
  const Eigen::Index half = (J2f.rows() - 2) / 2;  // 14 rows per epoch per drive, then 2 prior rows
  EXPECT_EQ(J2f.col(0).segment(half, half).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(J2f.col(1).head(half).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_LT((J2f - J2c).norm(), 0.05 * J2c.norm());
}

// PrimaryCache: points that move only noise-model parameters reuse the
// primary processing of an earlier evaluation; the evaluations are the same
// bits as without the cache (a calibration point misses and records).
TEST(IdentProblem, PrimaryCacheReusesPrimaryProcessingWithTheSameBits) {
  const replay::ReplayConfig c = test::ConfigFor();
  const std::vector<std::string> names = {"gyro.all.drift_sigma_deg_per_h", "accel.all.bias_tau_s",
                                          "gyro.z.scale_factor_ppm"};
  auto params = BindParameters(names, c);
  ASSERT_TRUE(params.ok());
  ObjectiveOptions plain;
  plain.threads = 2;
  ObjectiveOptions cached = plain;
  cached.primary_cache = std::make_shared<PrimaryCache>();
  auto a = Problem::Create({Case(c)}, *params, plain);
  auto b = Problem::Create({Case(c)}, *params, cached);
  ASSERT_TRUE(a.ok() && b.ok());
  const Eigen::VectorXd u = a->StartPoint();
  std::vector<Eigen::VectorXd> pts;
  for (int k = 0; k < 4; ++k) {
    Eigen::VectorXd v = u;
    v[k % 2] += 0.05 * (k + 1);  // noise-model coordinates: one primary output
    pts.push_back(v);
  }
  Eigen::VectorXd sf = u;
  sf[2] += 0.5;  // a scale factor: another
  pts.push_back(sf);
  const std::vector<Evaluation> ea = a->EvaluateMany(pts, true), eb0 = b->EvaluateMany({u}, true),
                                eb = b->EvaluateMany(pts, true);
  ASSERT_TRUE(eb0[0].ok);
  for (size_t k = 0; k < pts.size(); ++k) {
    ASSERT_TRUE(ea[k].ok && eb[k].ok) << k;
    EXPECT_EQ(0, std::memcmp(ea[k].residuals.data(), eb[k].residuals.data(), sizeof(double) * ea[k].residuals.size()))
        << k;
    ASSERT_EQ(ea[k].slots.size(), eb[k].slots.size());
    for (size_t j = 0; j < ea[k].slots.size(); ++j) {
      EXPECT_EQ(0, std::memcmp(ea[k].slots[j].S.data(), eb[k].slots[j].S.data(), sizeof(Mat3)));
    }
  }
  EXPECT_EQ(cached.primary_cache->misses(), 2);  // u, then the scale-factor point
  EXPECT_EQ(cached.primary_cache->hits(), 4);
}

// Without priors, only the sum of two coordinates is observed (information
// [[4, 4], [4, 4]]): both lie in the singular direction and get +inf, never
// a number. With the default priors (BindParameters: 1000 ppm, i.e. 10 solver
// units) the same data give the Laplace posterior (data + prior)^-1.
TEST(IdentProblem, PosteriorIsTheInverseOfDataPlusPriorInformation) {
  replay::ReplayConfig c = test::ConfigFor();
  Problem p = Make({"gyro.x.scale_factor_ppm", "gyro.y.scale_factor_ppm"}, ObjectiveKind::kResidualLeastSquares, c);
  ASSERT_TRUE(p.parameters()[0].prior.has_value());
  EXPECT_EQ(p.parameters()[0].prior->source, "default");
  EXPECT_DOUBLE_EQ(p.parameters()[0].prior->sigma, 1000.0);
  const Eigen::VectorXd u = p.StartPoint();
  Eigen::MatrixXd data(2, 2);
  data << 4.0, 4.0, 4.0, 4.0;
  const Posterior singular = MakePosterior(p, u, data);
  EXPECT_EQ(singular.rank, 1);
  EXPECT_FALSE(singular.determined[0]);
  EXPECT_TRUE(std::isinf(singular.sigma[0]));
  const Eigen::MatrixXd info = data + Eigen::MatrixXd::Identity(2, 2) * 1e-2;  // 1 / 10^2 per coordinate
  const Posterior post = MakePosterior(p, u, info);
  EXPECT_EQ(post.rank, 2);
  const Eigen::MatrixXd C = info.inverse();
  EXPECT_NEAR(post.sigma[0], std::sqrt(C(0, 0)) * 100.0, 1e-9);  // typical 100 ppm per solver unit
  EXPECT_NEAR(post.correlation(0, 1), C(0, 1) / C(0, 0), 1e-12);
  EXPECT_NEAR(post.information_gain[0], 10.0 / std::sqrt(C(0, 0)), 1e-9);
}

// Held coordinate H, estimated F: H is marginalized, not conditioned on.
// The estimate's sigma is the joint one, sqrt((A^-1)_FF), larger than the
// conditional 1/sqrt(A_FF) that treating H as exact would give; the written
// H (its factory value) is as uncertain as its prior.
TEST(IdentProblem, HeldParametersAreMarginalizedNotConditionedOn) {
  replay::ReplayConfig c = test::ConfigFor();
  Problem p = Make({"gyro.x.scale_factor_ppm", "gyro.y.scale_factor_ppm"}, ObjectiveKind::kResidualLeastSquares, c);
  const Eigen::VectorXd u = p.StartPoint();
  Eigen::MatrixXd info(2, 2);
  info << 9.0 + 1e-2, 2.0, 2.0, 1.0 + 1e-2;
  const Posterior post = MakePosterior(p, u, info, {false, true});
  const Eigen::MatrixXd C = info.inverse();
  EXPECT_NEAR(post.sigma[0], std::sqrt(C(0, 0)) * 100.0, 1e-9);  // typical 100 ppm per solver unit
  EXPECT_GT(post.sigma[0], 1.3 * 100.0 / std::sqrt(info(0, 0)));  // 44.5 vs 33.3
  EXPECT_NEAR(post.sigma[1], 1000.0, 1e-9);  // the prior
  EXPECT_NEAR(post.joint_sigma[1], std::sqrt(C(1, 1)) * 100.0, 1e-9);
  EXPECT_EQ(post.covariance_u(0, 1), 0.0);
  // The held coordinate's gain is the joint posterior's (what the data would give it).
  EXPECT_NEAR(post.information_gain[1], 10.0 / std::sqrt(C(1, 1)), 1e-9);
}

// The sandwich's score covariance: at the true parameter of a correctly
// specified drive the epoch scores are uncorrelated with covariance equal to
// the Fisher information, so B ~ A (and the sandwich changes no sigma by more
// than its sampling noise); a 30 % wrong GNSS noise model makes B != A.
TEST(IdentProblem, ScoreCovarianceMatchesTheFisherInformationWhenTheModelIsRight) {
  auto ratio = [](double gnss_sigma_truth_factor) {
    replay::ReplayConfig c = test::ConfigFor();
    c.calibration.gyro.scale_factor.z() = kTrueGyroZScalePpm * 1e-6;  // the truth
    c.filter.gnss.sigma_scale = gnss_sigma_truth_factor;
    Problem p = Make({"gyro.z.scale_factor_ppm"}, ObjectiveKind::kInnovationLikelihood, c);
    const Eigen::VectorXd u = p.StartPoint();
    const Evaluation at = p.Evaluate(u, true);
    p.FreezeGate(at);
    std::vector<Evaluation> plus, minus;
    Eigen::MatrixXd J, B;
    Eigen::VectorXd h;
    EXPECT_TRUE(p.Jacobian(u, 1e-2, &J, &plus, &minus, &h).ok());
    const Eigen::MatrixXd A = LikelihoodFisherInformation(p, at, plus, minus, h, 10, &B);
    const double prior = 1.0 / std::pow(p.parameters()[0].prior->sigma / 100.0, 2);
    return B(0, 0) / (A(0, 0) - prior);
  };
  const double right = ratio(1.0);
  EXPECT_GT(right, 0.6);
  EXPECT_LT(right, 1.6);
  // GNSS sigmas stated 2x too large: the innovations are smaller than S says,
  // and the observed score variance falls well below the Fisher information.
  EXPECT_LT(ratio(2.0), 0.6 * right);
}

TEST(IdentProblem, FisherInformationMatchesGaussNewtonForADeterministicParameter) {
  // For a parameter that moves the innovations but hardly S, the likelihood
  // Fisher information reduces to J'J of the whitened innovations.
  const replay::ReplayConfig c = test::ConfigFor();
  Problem lik = Make({"gyro.z.scale_factor_ppm"}, ObjectiveKind::kInnovationLikelihood, c);
  const Eigen::VectorXd u = lik.StartPoint();
  const Evaluation at = lik.Evaluate(u, true);
  std::vector<Evaluation> plus, minus;
  Eigen::MatrixXd J;
  Eigen::VectorXd h;
  ASSERT_TRUE(lik.Jacobian(u, 1e-2, &J, &plus, &minus, &h).ok());
  const Eigen::MatrixXd I = LikelihoodFisherInformation(lik, at, plus, minus, h);
  Problem ls = Make({"gyro.z.scale_factor_ppm"}, ObjectiveKind::kResidualLeastSquares, c);
  Eigen::MatrixXd Jls;
  ASSERT_TRUE(ls.Jacobian(u, 1e-2, &Jls).ok());
  const double gn = GaussNewtonInformation(Jls)(0, 0);
  ASSERT_GT(gn, 0.0);
  EXPECT_GT(I(0, 0) / gn, 0.7);
  EXPECT_LT(I(0, 0) / gn, 1.4);
}

TEST(IdentSolvers, CeresRecoversAScaleFactorWithAnHonestSigma) {
  const replay::ReplayConfig c = test::ConfigFor();
  Problem p = Make({"gyro.z.scale_factor_ppm"}, ObjectiveKind::kResidualLeastSquares, c);
  solvers::CeresOptions o;
  o.max_iterations = 8;
  auto r = solvers::SolveWithCeres(p, p.StartPoint(), o);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_LT(r->final_objective, r->initial_objective);
  const double est = p.Value(r->u, 0);
  ASSERT_EQ(r->ceres_covariance_u.rows(), 1);
  const double sigma = std::sqrt(r->ceres_covariance_u(0, 0)) * p.parameters()[0].def.typical;
  EXPECT_LT(sigma, 200.0);
  EXPECT_GT(sigma, 1.0);
  EXPECT_LT(std::abs(est - kTrueGyroZScalePpm), 3.0 * sigma + 20.0) << "estimate " << est << " sigma " << sigma;
}

TEST(IdentSolvers, NloptFindsTheGnssNoiseScaleAndTheFisherSigmaCoversIt) {
  replay::ReplayConfig c = test::ConfigFor();
  c.filter.gnss.sigma_scale = 2.5;  // the drive's GNSS sigmas are the true ones: truth 1
  Problem p = Make({"gnss.all.sigma_scale"}, ObjectiveKind::kInnovationLikelihood, c);
  solvers::NloptOptions o;
  o.algorithm = "LN_BOBYQA";
  o.max_evaluations = 40;
  o.xtol_rel = 1e-4;
  auto r = solvers::SolveWithNlopt(p, p.StartPoint(), o);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  const double est = p.Value(r->u, 0);
  Problem at = Make({"gnss.all.sigma_scale"}, ObjectiveKind::kInnovationLikelihood, c);
  at.Rebase(r->u);
  const Eigen::VectorXd u = at.StartPoint();
  const Evaluation e = at.Evaluate(u, true);
  std::vector<Evaluation> plus, minus;
  Eigen::MatrixXd J;
  Eigen::VectorXd h;
  ASSERT_TRUE(at.Jacobian(u, 1e-3, &J, &plus, &minus, &h).ok());
  const Posterior post = MakePosterior(at, u, LikelihoodFisherInformation(at, e, plus, minus, h));
  const double sigma = post.sigma[0];
  EXPECT_GT(sigma, 0.005);
  EXPECT_LT(sigma, 0.2);
  EXPECT_LT(std::abs(est - 1.0), 3.0 * sigma + 0.02) << "estimate " << est << " sigma " << sigma;
  EXPECT_LT(r->final_objective, r->initial_objective);
  // The trace is monotone in "best".
  for (size_t i = 1; i < r->trace.size(); ++i) EXPECT_LE(r->trace[i].best, r->trace[i - 1].best);
}

// A local run that stops early (here: a loose ftol_abs ends the first run
// after a few steps) is restarted from its best point; the restarts stay in
// the start's evaluation budget and the result is never worse.
TEST(IdentSolvers, NloptRestartsALocalRunThatStoppedWhileStillImproving) {
  replay::ReplayConfig c = test::ConfigFor();
  c.filter.gnss.sigma_scale = 2.5;  // truth 1
  auto solve = [&](int restarts) {
    Problem p = Make({"gnss.all.sigma_scale"}, ObjectiveKind::kInnovationLikelihood, c);
    solvers::NloptOptions o;
    o.algorithm = "LN_BOBYQA";
    o.max_evaluations = 30;
    o.ftol_abs = 20.0;
    o.max_restarts = restarts;
    auto r = solvers::SolveWithNlopt(p, p.StartPoint(), o);
    EXPECT_TRUE(r.ok()) << r.error().ToString();
    EXPECT_LE(r->iterations, 30);
    return std::make_pair(*r, p.Value(r->u, 0));
  };
  const auto [once, est_once] = solve(0);
  const auto [restarted, est_restarted] = solve(10);
  EXPECT_EQ(once.termination.find("restart"), std::string::npos) << once.termination;
  EXPECT_NE(restarted.termination.find("restart"), std::string::npos) << restarted.termination;
  EXPECT_LT(restarted.final_objective, once.final_objective - 0.05)
      << once.termination << " / " << restarted.termination;
  EXPECT_LT(std::abs(est_restarted - 1.0), std::abs(est_once - 1.0)) << est_once << " -> " << est_restarted;
  auto bad = solvers::NloptOptions{};
  bad.max_restarts = -1;
  Problem p = Make({"gnss.all.sigma_scale"}, ObjectiveKind::kInnovationLikelihood, c);
  EXPECT_FALSE(solvers::SolveWithNlopt(p, p.StartPoint(), bad).ok());
}

// NLopt's stochastic algorithms draw from its Mersenne twister, whose state
// is thread-local in NLopt 2.7 (libnlopt's TLS segment holds it), and the
// adapter seeds it on the solving thread before every start: two solves on
// two threads at once give the same bits as one alone.
TEST(IdentSolvers, NloptStochasticSolvesAreRepeatableWhenRunConcurrently) {
  replay::ReplayConfig c = test::ConfigFor();
  c.filter.gnss.sigma_scale = 2.5;
  solvers::NloptOptions o;
  o.algorithm = "GN_CRS2_LM";  // initial population and every trial point drawn at random
  o.max_evaluations = 24;
  o.seed = 7;
  auto solve = [&](Eigen::VectorXd* u) {
    Problem p = Make({"gnss.all.sigma_scale"}, ObjectiveKind::kInnovationLikelihood, c, 1);
    auto r = solvers::SolveWithNlopt(p, p.StartPoint(), o);
    ASSERT_TRUE(r.ok()) << r.error().ToString();
    *u = r->u;
  };
  Eigen::VectorXd alone, a, b;
  solve(&alone);
  std::thread ta([&] { solve(&a); });
  std::thread tb([&] { solve(&b); });
  ta.join();
  tb.join();
  ASSERT_EQ(alone.size(), 1);
  EXPECT_EQ(std::memcmp(alone.data(), a.data(), sizeof(double)), 0) << alone[0] << " vs " << a[0];
  EXPECT_EQ(std::memcmp(alone.data(), b.data(), sizeof(double)), 0) << alone[0] << " vs " << b[0];
}

solvers::IdentifyResult RunWorkflow(int threads, const std::vector<std::string>& names, int max_rounds = 1,
                                    int nlopt_evaluations = 25) {
  replay::ReplayConfig c = test::ConfigFor();
  c.filter.gnss.sigma_scale = 2.0;
  auto p = BindParameters(names, c);
  EXPECT_TRUE(p.ok());
  // This 8-minute drive has four turns: a scale factor is known to ~150 ppm.
  for (auto& q : *p) {
    if (q.def.name == "gyro.z.scale_factor_ppm") q.def.hold_sigma = 300.0;
  }
  solvers::IdentifyOptions o;
  o.objective_options.threads = threads;
  o.nlopt.max_evaluations = nlopt_evaluations;
  o.ceres.max_iterations = 5;
  o.max_rounds = max_rounds;
  auto r = solvers::Identify({Case(c)}, {}, *p, o);
  EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().ToString());
  return std::move(*r);
}

TEST(IdentWorkflow, AutoWorkflowUpdatesObservableAndHoldsUnobservableParameters) {
  // Constant temperature: the thermal coefficient has no information at all,
  // so its posterior is its prior (gain 1) and it is held.
  const auto r = RunWorkflow(2, {"gnss.all.sigma_scale", "gyro.z.scale_factor_ppm", "accel.x.bias_thermal_ug_per_degC"});
  ASSERT_EQ(r.parameters.size(), 3u);
  EXPECT_TRUE(r.parameters[0].updated) << r.parameters[0].reason;
  EXPECT_TRUE(r.parameters[1].updated) << r.parameters[1].reason;
  EXPECT_LT(std::abs(r.parameters[1].estimate - kTrueGyroZScalePpm), 3 * r.parameters[1].sigma + 20);
  EXPECT_GT(r.parameters[1].information_gain, 2.0);
  EXPECT_FALSE(r.parameters[2].updated);
  EXPECT_EQ(r.parameters[2].value, r.parameters[2].factory);
  EXPECT_NE(r.parameters[2].reason.find("information gain"), std::string::npos) << r.parameters[2].reason;
  EXPECT_NEAR(r.parameters[2].information_gain, 1.0, 0.01);
  EXPECT_DOUBLE_EQ(r.parameters[2].sigma, r.parameters[2].prior_sigma);  // written at factory: the prior's sigma
  EXPECT_EQ(r.rank, 3);  // a proper prior on every parameter: no rank deficiency
  // Deterministic stage, stochastic stage, joint stage; the posterior again at
  // the written calibration after the thermal coefficient was held.
  ASSERT_EQ(r.stages.size(), 3u);
  EXPECT_EQ(r.stages[0].stage, "deterministic");
  EXPECT_EQ(r.stages[0].solve.solver, "ceres");
  EXPECT_EQ(r.stages[1].solve.solver, "nlopt");
  EXPECT_EQ(r.stages[2].stage, "joint");
  EXPECT_EQ(r.stages[2].parameters.size(), 3u);
  EXPECT_EQ(r.hold_passes, 2);
  // The field config carries the estimate with its sigma; the likelihood improved.
  EXPECT_NEAR(r.configs[0].calibration.gyro.scale_factor.z() * 1e6, r.parameters[1].value, 1e-9);
  EXPECT_NEAR(r.unit_config.calibration.gyro.scale_factor_sigma.z() * 1e6, r.parameters[1].sigma, 1e-9);
  EXPECT_LT(r.after[0].innovation_objective, r.before[0].innovation_objective);
}

// One model, one posterior (issue 12, item 1): with a parameter held, the
// sigmas in the result are those of a fresh posterior computed at the written
// calibration (held parameters at their factory values, marginalized), not at
// the joint optimum where the held one had moved.
TEST(IdentWorkflow, ReportedSigmasAreThoseOfAFreshPosteriorAtTheWrittenCalibration) {
  const std::vector<std::string> names = {"gnss.all.sigma_scale", "gyro.z.scale_factor_ppm", "gyro.z.turn_on_bias_deg_per_h"};
  replay::ReplayConfig c = test::ConfigFor();
  c.filter.gnss.sigma_scale = 2.0;
  auto p = BindParameters(names, c);
  ASSERT_TRUE(p.ok());
  // A tight prior on the turn-on bias: the data cannot halve it, so it is
  // held; it correlates with the scale factor through the turns.
  (*p)[2].prior = Prior{0.0, 0.02, "config"};
  solvers::IdentifyOptions o;
  o.nlopt.max_evaluations = 12;
  o.ceres.max_iterations = 4;
  auto r = solvers::Identify({Case(c)}, {}, *p, o);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  ASSERT_TRUE(r->parameters[1].updated) << r->parameters[1].reason;
  ASSERT_FALSE(r->parameters[2].updated);
  EXPECT_EQ(r->parameters[2].value, 0.0);
  // Fresh: the same parameters and priors on the written config.
  auto fresh = Problem::Create({Case(r->configs[0])}, *p, o.objective_options);
  ASSERT_TRUE(fresh.ok());
  const Eigen::VectorXd u = fresh->StartPoint();
  const Evaluation at = fresh->Evaluate(u, true);
  ASSERT_TRUE(at.ok) << at.error;
  fresh->FreezeGate(at);
  Eigen::MatrixXd J;
  std::vector<Evaluation> plus, minus;
  Eigen::VectorXd h;
  // The workflow's scheme (forward by default: minus stays empty).
  ASSERT_EQ(o.differences, Differences::kForward);
  ASSERT_TRUE(fresh->ForwardJacobian(u, o.posterior_step, at, &J, &plus, &h).ok());
  const Posterior post =
      MakePosterior(*fresh, u, LikelihoodFisherInformation(*fresh, at, plus, minus, h), {false, false, true});
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r->parameters[i].sigma, post.sigma[i], 1e-6 * post.sigma[i]) << r->parameters[i].name;
  }
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(r->parameters[i].information_gain, post.information_gain[i], 1e-6 * post.information_gain[i]);
  }
  // A held parameter reports the gain that held it, the number its reason quotes.
  char gain[32];
  std::snprintf(gain, sizeof gain, "information gain %.3g <", r->parameters[2].information_gain);
  EXPECT_NE(r->parameters[2].reason.find(gain), std::string::npos) << r->parameters[2].reason;
  // The written bias is as uncertain as its prior.
  EXPECT_NEAR(r->parameters[2].sigma, 0.02, 1e-12);
}

// Restricted likelihood: with turn-on biases estimated, the joint maximum
// profiles them out and the GM sigma comes out low (the biases take each
// run's GM level). The Cox-Reid step integrates them out: it raises the GM
// sigma (a larger sigma makes the biases less determined, ln det A_bb falls)
// and re-fits the biases. Without turn-on biases there is no step.
TEST(IdentWorkflow, RestrictedLikelihoodStepRaisesTheDriftSigmaWhenBiasesAreEstimated) {
  replay::ReplayConfig c = test::ConfigFor();
  auto run = [&](const std::vector<std::string>& names) {
    auto p = BindParameters(names, c);
    EXPECT_TRUE(p.ok());
    solvers::IdentifyOptions o;
    o.nlopt.max_evaluations = 12;
    o.ceres.max_iterations = 3;
    auto r = solvers::Identify({Case(c)}, {}, *p, o);
    EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.error().ToString());
    return std::move(*r);
  };
  const auto with = run({"accel.all.bias_sigma_ug", "accel.x.turn_on_bias_ug", "accel.y.turn_on_bias_ug",
                         "accel.z.turn_on_bias_ug"});
  double d_sigma = 0;
  bool biases_moved = false;
  for (const auto& [name, d] : with.restricted_step) {
    if (name == "accel.all.bias_sigma_ug") d_sigma = d;
    if (name.find("turn_on_bias") != std::string::npos && d != 0.0) biases_moved = true;
  }
  EXPECT_GT(d_sigma, 0.0);
  EXPECT_TRUE(biases_moved);
  const auto without = run({"accel.all.bias_sigma_ug", "gyro.z.scale_factor_ppm"});
  EXPECT_TRUE(without.restricted_step.empty());
}

TEST(IdentWorkflow, OutputsAreBitwiseIdenticalAcrossThreadCounts) {
  const std::vector<std::string> names = {"gnss.all.sigma_scale", "gyro.z.scale_factor_ppm"};
  // One round with a small budget: both stages, the posterior and the scores
  // still run, at a third of the cost (this test is the longest under ASan).
  const auto a = RunWorkflow(1, names, 1, 12);
  const auto b = RunWorkflow(2, names, 1, 12);
  solvers::IdentifyOptions o;
  solvers::OutputContext ctx;
  nlohmann::json qa = solvers::QaJson(a, o, ctx), qb = solvers::QaJson(b, o, ctx);
  qa.erase("run");
  qb.erase("run");
  EXPECT_EQ(qa.dump(), qb.dump());
  EXPECT_EQ(solvers::CalibrationJson(a, o).dump(), solvers::CalibrationJson(b, o).dump());
}

}  // namespace
}  // namespace sinsid::ident
