#pragma once
// The identification problem: the replay engine as a deterministic objective
// over one or several drives with shared (or per-drive) parameters.
//
// Residual vector r(u) of fixed length (slots keyed by drive, GNSS epoch and
// observation kind, so the length never depends on which updates the robust
// gate rejected; an absent observation contributes 0):
//   innovation slots  L_k^-1 nu_k (3 per position and per velocity update),
//                     S_k = L_k L_k' the innovation covariance; every GNSS
//                     update counts, also those the filter's gate rejected
//                     (|L^-1 nu|^2 capped at outlier_d2_cap);
//   log-det slots     sqrt(ln det S_k + C), C = kLogDetOffset, so that
//                     sum r^2 = sum_k (nu_k' S_k^-1 nu_k + ln det S_k) + const,
//                     the innovation likelihood (-2 ln L up to constants)
//                     of the stochastic parameters (alpha, sigma, noise);
//   outage slots      INS minus GNSS position / sigma_pos and velocity /
//                     sigma_vel at every withheld epoch of every outage window
//                     (the paper's tuning criterion, as residuals);
//   prior slots       (u - u_prior) / sigma_u.
// Objective F(u) = sum r^2. Which slot groups are active is ObjectiveKind.
//
// Evaluations are pure functions of u: Evaluate() may run concurrently;
// EvaluateMany() spreads point x drive tasks over threads (or MPI ranks,
// solvers/mpi) and returns results in input order, so every result is
// bitwise independent of the thread and rank count.
#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Dense>

#include "sinsid/core/status.hpp"
#include "sinsid/ident/parameters.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/replay/replay.hpp"

namespace sinsid::ident {

/// Finite differences of the replay (Problem::Jacobian, the workflow's
/// posterior and restricted-likelihood step, the Ceres stages):
///   central  (r(u + h e_i) - r(u - h e_i)) / 2h: 2n replays, error O(h^2);
///   forward  (r(u + h e_i) - r(u)) / h with the replay at u that the caller
///            already has: n replays, error O(h) (docs/identification.md).
enum class Differences { kCentral, kForward };
const char* ToString(Differences d);
Expected<Differences> DifferencesFromString(const std::string& s);

enum class ObjectiveKind {
  kInnovationLikelihood,  ///< innovation + log-det slots (stochastic parameters)
  kOutagePrediction,      ///< outage slots
  kResidualLeastSquares,  ///< innovation + outage slots (deterministic parameters)
};
const char* ToString(ObjectiveKind k);
Expected<ObjectiveKind> ObjectiveKindFromString(const std::string& s);

/// ln det S offset of the log-det slots: sqrt(ln det S + C) stays real for
/// S down to (4.5e-5)^2 per axis (SI units); below, the slot is clamped at 0.
inline constexpr double kLogDetOffset = 60.0;

struct DriveCase {
  std::string name;                 ///< for messages and the QA record
  const io::Drive* drive = nullptr; ///< not owned; must outlive the problem
  replay::ReplayConfig config;      ///< starting (factory) config of this drive
  const replay::ReferenceTrajectory* reference = nullptr;  ///< optional truth
};

struct DrivePart;
struct DriveTask;
struct ObjectiveOptions;

/// Primary-processing outputs of recent replays, per drive, keyed by
/// replay::PrimaryKey (thread-safe): an evaluation whose calibration and
/// primary options equal an earlier one's (a point that moves only
/// Gauss-Markov or noise parameters) starts from the recorded increments
/// instead of running primary processing again. The result is bit-identical
/// (a replay of the same increments). Memory: at most kPerDrive outputs per
/// drive, 64 bytes per navigation epoch each.
class PrimaryCache {
 public:
  static constexpr size_t kPerDrive = 2;
  std::shared_ptr<const replay::PrimaryOutput> Find(const io::Drive* drive, const std::string& key);
  /// An empty output to record into (recycled from an evicted one when possible).
  std::shared_ptr<replay::PrimaryOutput> Acquire();
  void Put(const io::Drive* drive, std::string key, std::shared_ptr<replay::PrimaryOutput> out);
  int64_t hits() const { return hits_.load(); }
  int64_t misses() const { return misses_.load(); }

 private:
  struct Entry {
    std::string key;
    std::shared_ptr<replay::PrimaryOutput> out;
  };
  std::mutex mu_;
  std::vector<std::pair<const io::Drive*, std::vector<Entry>>> drives_;
  std::vector<std::shared_ptr<replay::PrimaryOutput>> spare_;
  std::atomic<int64_t> hits_{0}, misses_{0};
};
/// Runs per-drive evaluation tasks and returns their parts in input order
/// (e.g. over MPI ranks, solvers/mpi/). Results must equal EvaluateDrive's.
using DriveEvaluator = std::function<std::vector<DrivePart>(const std::vector<DriveTask>&, const ObjectiveOptions&)>;

struct ObjectiveOptions {
  ObjectiveKind kind = ObjectiveKind::kInnovationLikelihood;
  double outage_position_sigma_m = 10.0;   ///< outage slot scale (position)
  double outage_velocity_sigma_mps = 0.5;  ///< outage slot scale (velocity)
  bool use_velocity = true;                ///< velocity innovations/outage errors
  /// Cap on nu' S^-1 nu per observation (outliers; 0 = none). Applies to
  /// rejected and applied updates alike, so the observation set is fixed.
  double outlier_d2_cap = 100.0;
  int threads = 2;                         ///< EvaluateMany workers (results do not depend on it)
  /// Set once (not per sample): where the per-drive tasks of an evaluation
  /// run; null = threads of this process. Results do not depend on it.
  std::shared_ptr<const DriveEvaluator> evaluator;
  /// Set once: reuse of primary processing across evaluations (PrimaryCache;
  /// solvers::Identify makes one per run); null = none. Results do not depend on it.
  std::shared_ptr<PrimaryCache> primary_cache;
};

/// Per-slot observation data of one evaluation (for the Fisher information).
struct SlotObservation {
  bool present = false;
  int8_t outcome = -1;  ///< filter::UpdateOutcome of the update (-1: none)
  Vec3 nu = Vec3::Zero();
  Mat3 S = Mat3::Identity();
};

struct Evaluation {
  bool ok = false;
  std::string error;         ///< replay error when !ok
  Eigen::VectorXd residuals; ///< fixed length Problem::num_residuals()
  double objective = 0.0;    ///< sum of squared residuals
  /// Per drive: the replay's own metrics (for QA before/after).
  std::vector<double> innovation_objective, outage_ds_rms_m, outage_ds_max_m, rms_position_innovation_m,
      rms_velocity_innovation_mps, truth_outage_ds_rms_m;
  std::vector<SlotObservation> slots;  ///< innovation slots (2 per GNSS epoch per drive), when requested
  int64_t updates_rejected = 0, updates_applied = 0;
};

/// One drive's share of an evaluation: a pure function of (drive, config,
/// reference, objective options), so it can run in any process.
struct DriveTask {
  int drive = 0;                                        ///< index in Problem::drives()
  const io::Drive* data = nullptr;
  const replay::ReferenceTrajectory* reference = nullptr;
  replay::ReplayConfig config;                          ///< ConfigAt(u, drive)
  bool with_slots = false;
};
// A task's primary processing is looked up in ObjectiveOptions::primary_cache
// when there is one (EvaluateDrive); tasks sent to other ranks carry none.

/// Result of a DriveTask: the drive's rows (local offsets, 14 per GNSS
/// epoch), its slots and replay metrics; Problem merges parts in drive order.
struct DrivePart {
  bool ok = false;
  std::string error;
  Eigen::VectorXd rows;
  std::vector<SlotObservation> slots;  ///< 2 per GNSS epoch, when with_slots
  double innovation_objective = 0, outage_ds_rms_m = 0, outage_ds_max_m = 0, rms_position_innovation_m = 0,
         rms_velocity_innovation_mps = 0, truth_outage_ds_rms_m = 0;
  int64_t updates_rejected = 0, updates_applied = 0;
  double replay_seconds = 0;  ///< not part of the result (timing only)
};

/// The replay of one task and its residual rows (the only place they are made).
/// `execution` says how the replay runs, never what it gives (replay::ReplayExecution).
DrivePart EvaluateDrive(const DriveTask& task, const ObjectiveOptions& options,
                        const replay::ReplayExecution& execution = {});
/// EvaluateDrive over several tasks on options.threads threads, in input order
/// (a single task with two threads or more: primary processing on the second).
std::vector<DrivePart> EvaluateDrives(const std::vector<DriveTask>& tasks, const ObjectiveOptions& options);

class Problem {
 public:
  /// Validates the parameters against the drives (per-drive parameters get one
  /// solver coordinate per drive) and runs nothing yet.
  static Expected<Problem> Create(std::vector<DriveCase> drives, std::vector<Parameter> params,
                                  ObjectiveOptions options);

  int num_parameters() const { return static_cast<int>(coords_.size()); }
  int num_residuals() const { return num_residuals_; }
  const std::vector<Parameter>& parameters() const { return params_; }
  const std::vector<DriveCase>& drives() const { return drives_; }
  const ObjectiveOptions& options() const { return options_; }
  void set_kind(ObjectiveKind k) { options_.kind = k; }

  /// Solver coordinate i: which parameter, and which drive (-1 shared).
  struct Coordinate {
    int parameter;
    int drive;
    std::string label;  ///< name, or name@drive
  };
  const std::vector<Coordinate>& coordinates() const { return coords_; }

  /// Residual rows grouped as the solver's residual blocks: one per
  /// observation (3 rows, robust loss applies) or per log-det / prior slot
  /// (1 row, never robustified); only the groups the objective kind uses.
  struct ResidualGroup {
    int first_row;
    int size;
    bool robust;
  };
  std::vector<ResidualGroup> ActiveResidualGroups() const;

  /// Starting point (factory values) and bounds in solver coordinates.
  Eigen::VectorXd StartPoint() const;
  Eigen::VectorXd LowerBounds() const;
  Eigen::VectorXd UpperBounds() const;
  /// Parameter value (edge unit) of coordinate i at u.
  double Value(const Eigen::VectorXd& u, int i) const;
  /// The config of drive d at u (the drive's start config with u applied).
  replay::ReplayConfig ConfigAt(const Eigen::VectorXd& u, int d) const;
  /// Replace the starting point (values of the start configs) by u.
  void Rebase(const Eigen::VectorXd& u);

  /// One evaluation (a batch of one: its drives run as parallel tasks,
  /// through options().evaluator when set). Thread-safe. only_drive >= 0
  /// replays that drive alone (the others' slots stay 0: for derivatives by
  /// a per-drive coordinate, which cannot move them).
  Evaluation Evaluate(const Eigen::VectorXd& u, bool with_slots = false, int only_drive = -1) const;
  /// Several points: tasks point x drive on options().threads threads (or
  /// the evaluator), merged per point in drive order, so results are bitwise
  /// independent of where tasks ran; only_drive[i] (when given) as in Evaluate.
  std::vector<Evaluation> EvaluateMany(const std::vector<Eigen::VectorXd>& points, bool with_slots = false,
                                       const std::vector<int>& only_drive = {}) const;
  /// Drive of innovation slot k (Evaluation::slots index).
  int SlotDrive(size_t k) const;

  /// Central-difference Jacobian dr/du (num_residuals x num_parameters): the
  /// 2n perturbed replays run in parallel; step h_i = step * max(1, |u_i|)
  /// (pulled inside the bounds). Also returns the evaluations at u +- h e_i
  /// in *plus / *minus when given (for the Fisher information).
  Status Jacobian(const Eigen::VectorXd& u, double step, Eigen::MatrixXd* J, std::vector<Evaluation>* plus = nullptr,
                  std::vector<Evaluation>* minus = nullptr, Eigen::VectorXd* h_out = nullptr) const;
  /// Forward-difference Jacobian (r(u + h_i e_i) - r(u)) / h_i from `at`, the
  /// evaluation at u (with slots when *plus is wanted for the Fisher
  /// information): n replays in parallel. h_i = step * max(1, |u_i|), negated
  /// (a backward difference) where u + h_i e_i would pass the upper bound, and
  /// shrunk where neither side has room; *h_out holds the signed steps.
  Status ForwardJacobian(const Eigen::VectorXd& u, double step, const Evaluation& at, Eigen::MatrixXd* J,
                         std::vector<Evaluation>* plus = nullptr, Eigen::VectorXd* h_out = nullptr) const;
  /// ForwardJacobian from `at` (*minus left empty, as LikelihoodFisherInformation
  /// reads forward differences) or the central Jacobian (`at` unused).
  Status Differentiate(Differences scheme, const Eigen::VectorXd& u, double step, const Evaluation& at,
                       Eigen::MatrixXd* J, std::vector<Evaluation>* plus = nullptr,
                       std::vector<Evaluation>* minus = nullptr, Eigen::VectorXd* h_out = nullptr) const;

  /// Freeze the filter's gate decisions at those of `at` (an evaluation with
  /// slots) for every later evaluation, so derivatives see the smooth model;
  /// Unfreeze() restores normal gating.
  void FreezeGate(const Evaluation& at);
  void Unfreeze() { frozen_.clear(); }

  /// Counters (atomic: shared by solver threads).
  int64_t evaluations() const { return evaluations_->load(); }
  double replay_seconds() const { return static_cast<double>(replay_ns_->load()) * 1e-9; }

 private:
  Problem() = default;
  std::vector<DriveCase> drives_;
  std::vector<Parameter> params_;
  ObjectiveOptions options_;
  std::vector<Coordinate> coords_;
  std::vector<int> gnss_offset_;  ///< first innovation-slot group of each drive
  std::vector<std::shared_ptr<const std::vector<int8_t>>> frozen_;  ///< per drive, FreezeGate
  int num_innov_groups_ = 0;      ///< sum of GNSS epochs over drives
  int num_residuals_ = 0;
  std::shared_ptr<std::atomic<int64_t>> evaluations_ = std::make_shared<std::atomic<int64_t>>(0);
  std::shared_ptr<std::atomic<int64_t>> replay_ns_ = std::make_shared<std::atomic<int64_t>>(0);
};

/// Posterior of the parameters at u (Laplace approximation: the data's
/// Fisher information plus the priors), for a calibration in which the
/// `held` coordinates stay at their factory values: they are marginalized
/// (their uncertainty stays in the others' sigmas), and their written value is
/// as uncertain as its prior (docs/identification.md section 4). Natural units
/// are the edge units of the parameters.
struct Posterior {
  Eigen::MatrixXd information;         ///< data + prior information, solver coordinates
  Eigen::MatrixXd joint_covariance_u;  ///< its inverse: every coordinate estimated
  /// Covariance of the written calibration: the joint covariance, with each
  /// held coordinate's row and column replaced by its prior variance.
  Eigen::MatrixXd covariance_u;
  Eigen::VectorXd sigma;               ///< natural units, sqrt(diag covariance_u)
  Eigen::VectorXd joint_sigma;         ///< natural units, sqrt(diag joint_covariance_u)
  Eigen::VectorXd prior_sigma_u;       ///< solver units (+inf without a prior)
  /// prior sigma / joint posterior sigma (solver units).
  Eigen::VectorXd information_gain;
  Eigen::MatrixXd correlation;         ///< of covariance_u
  std::vector<bool> held;
  /// sqrt(sandwich variance / Laplace variance) per coordinate (1 without a
  /// score covariance): how much the data's own residuals say the model
  /// understates the uncertainty; sigmas use max(1, factor).
  Eigen::VectorXd model_error_factor;
  /// false: the coordinate lies in a numerically singular direction of the
  /// information (only possible for a coordinate without a prior): sigma +inf.
  std::vector<bool> determined;
  int rank = 0;
  double condition_number = 0;
};

/// Expected Fisher information of the innovation likelihood (the Cramer-Rao
/// bound is its inverse), from central differences of nu_k and S_k (or
/// forward ones, (plus - at) / h, when `minus` is empty: ForwardJacobian):
///   I_ij = sum_k dnu_k/du_i' S_k^-1 dnu_k/du_j + 1/2 tr(S_k^-1 dS_k/du_i S_k^-1 dS_k/du_j)
/// plus 1/sigma_u^2 on the diagonal for priors.
/// With score_covariance: also the Newey-West covariance of the per-epoch
/// scores s_e = -d(nu_e' S_e^-1 nu_e + ln det S_e)/du / 2 (Bartlett weights up
/// to hac_lag_epochs GNSS epochs within a drive), for the sandwich covariance.
Eigen::MatrixXd LikelihoodFisherInformation(const Problem& p, const Evaluation& at, const std::vector<Evaluation>& plus,
                                            const std::vector<Evaluation>& minus, const Eigen::VectorXd& h,
                                            int hac_lag_epochs = 0, Eigen::MatrixXd* score_covariance = nullptr);
/// Gauss-Newton information J'J of the residuals (priors included in J).
Eigen::MatrixXd GaussNewtonInformation(const Eigen::MatrixXd& J);
/// The posterior at u from an information matrix (data + priors, e.g.
/// LikelihoodFisherInformation), with `held` coordinates (empty: none) at
/// their factory values (u must hold those). Eigenvalues below
/// rel_tol x max (Jacobi-scaled) count as singular.
/// With score_covariance (LikelihoodFisherInformation), each coordinate's
/// variance is widened to the sandwich's where that is larger
/// (Posterior::model_error_factor).
Posterior MakePosterior(const Problem& p, const Eigen::VectorXd& u, const Eigen::MatrixXd& information,
                        const std::vector<bool>& held = {}, double rel_tol = 1e-12,
                        const Eigen::MatrixXd* score_covariance = nullptr);

}  // namespace sinsid::ident
