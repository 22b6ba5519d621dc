// The replay as an objective (include/sinsid/ident/problem.hpp).
#include "sinsid/ident/problem.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <thread>

namespace sinsid::ident {
namespace {

// Slot groups per drive with G GNSS epochs (rows):
//   innovation  [0, 6G)          epoch e, kind k (0 pos, 1 vel): rows 6e + 3k .. +2
//   log-det     [6G, 8G)         row 6G + 2e + k
//   outage      [8G, 14G)        row 8G + 6e + 3k .. +2
constexpr int kRowsPerEpoch = 14;

double SolverSigmaOfPrior(const Parameter& p) {
  return p.def.transform == Transform::kLog ? p.prior->sigma / p.prior->value : p.prior->sigma / p.def.typical;
}

}  // namespace

const char* ToString(ObjectiveKind k) {
  switch (k) {
    case ObjectiveKind::kInnovationLikelihood: return "innovation_likelihood";
    case ObjectiveKind::kOutagePrediction: return "outage_prediction";
    case ObjectiveKind::kResidualLeastSquares: return "residual_least_squares";
  }
  return "?";
}

const char* ToString(Differences d) { return d == Differences::kForward ? "forward" : "central"; }

Expected<Differences> DifferencesFromString(const std::string& s) {
  if (s == "forward") return Differences::kForward;
  if (s == "central") return Differences::kCentral;
  return Error{ErrorCode::kBadUsage, "differences", 0, s, "unknown finite differences (forward, central)"};
}

Expected<ObjectiveKind> ObjectiveKindFromString(const std::string& s) {
  if (s == "innovation_likelihood" || s == "likelihood") return ObjectiveKind::kInnovationLikelihood;
  if (s == "outage_prediction" || s == "outage") return ObjectiveKind::kOutagePrediction;
  if (s == "residual_least_squares" || s == "residuals") return ObjectiveKind::kResidualLeastSquares;
  return Error{ErrorCode::kBadUsage, "objective", 0, s,
               "unknown objective (likelihood, outage, residuals)"};
}

Expected<Problem> Problem::Create(std::vector<DriveCase> drives, std::vector<Parameter> params, ObjectiveOptions options) {
  if (drives.empty()) return Error{ErrorCode::kBadUsage, "identify", 0, "drives", "no drive given"};
  if (params.empty()) return Error{ErrorCode::kBadUsage, "identify", 0, "parameters", "no parameter to identify"};
  Problem p;
  for (const auto& d : drives) {
    if (d.drive == nullptr) return Error{ErrorCode::kBadUsage, "identify", 0, d.name, "drive not loaded"};
    std::string why;
    if (!d.config.IsValid(&why)) return Error{ErrorCode::kBadUsage, d.name, 0, "config", why};
  }
  for (size_t i = 0; i < params.size(); ++i) {
    const Parameter& q = params[i];
    if (!(q.lower < q.upper) || q.factory < q.lower || q.factory > q.upper) {
      return Error{ErrorCode::kBadUsage, "identify", 0, q.def.name, "starting value outside [lower, upper]"};
    }
    if (q.prior && !(q.prior->sigma > 0 && (q.def.transform == Transform::kLinear || q.prior->value > 0))) {
      return Error{ErrorCode::kBadUsage, "identify", 0, q.def.name, "prior needs sigma > 0 (and value > 0 for log parameters)"};
    }
    if (q.per_drive && drives.size() > 1) {
      for (size_t d = 0; d < drives.size(); ++d) {
        p.coords_.push_back({static_cast<int>(i), static_cast<int>(d), q.def.name + "@" + drives[d].name});
      }
    } else {
      p.coords_.push_back({static_cast<int>(i), -1, q.def.name});
    }
  }
  int groups = 0;
  for (const auto& d : drives) {
    p.gnss_offset_.push_back(groups);
    groups += static_cast<int>(d.drive->gnss.size());
  }
  p.num_innov_groups_ = groups;
  int priors = 0;
  for (const auto& c : p.coords_) priors += params[c.parameter].prior ? 1 : 0;
  p.num_residuals_ = kRowsPerEpoch * groups + priors;
  p.drives_ = std::move(drives);
  p.params_ = std::move(params);
  p.options_ = options;
  return p;
}

std::vector<Problem::ResidualGroup> Problem::ActiveResidualGroups() const {
  std::vector<ResidualGroup> g;
  const bool innov = options_.kind != ObjectiveKind::kOutagePrediction;
  const bool logdet = options_.kind == ObjectiveKind::kInnovationLikelihood;
  const bool outage = options_.kind != ObjectiveKind::kInnovationLikelihood;
  const int kinds = options_.use_velocity ? 2 : 1;
  for (size_t d = 0; d < drives_.size(); ++d) {
    const int G = static_cast<int>(drives_[d].drive->gnss.size());
    const int base = kRowsPerEpoch * gnss_offset_[d];
    for (int e = 0; e < G; ++e) {
      for (int k = 0; k < kinds; ++k) {
        if (innov) g.push_back({base + 6 * e + 3 * k, 3, true});
        if (logdet) g.push_back({base + 6 * G + 2 * e + k, 1, false});
        if (outage) g.push_back({base + 8 * G + 6 * e + 3 * k, 3, true});
      }
    }
  }
  for (int r = kRowsPerEpoch * num_innov_groups_; r < num_residuals_; ++r) g.push_back({r, 1, false});
  return g;
}

Eigen::VectorXd Problem::StartPoint() const {
  Eigen::VectorXd u(num_parameters());
  for (int i = 0; i < num_parameters(); ++i) {
    const Parameter& q = params_[coords_[i].parameter];
    const int d = std::max(coords_[i].drive, 0);
    u[i] = ToSolver(q, GetValue(q.def, drives_[d].config));
  }
  return u;
}

Eigen::VectorXd Problem::LowerBounds() const {
  Eigen::VectorXd u(num_parameters());
  for (int i = 0; i < num_parameters(); ++i) u[i] = ToSolver(params_[coords_[i].parameter], params_[coords_[i].parameter].lower);
  return u;
}

Eigen::VectorXd Problem::UpperBounds() const {
  Eigen::VectorXd u(num_parameters());
  for (int i = 0; i < num_parameters(); ++i) u[i] = ToSolver(params_[coords_[i].parameter], params_[coords_[i].parameter].upper);
  return u;
}

double Problem::Value(const Eigen::VectorXd& u, int i) const { return FromSolver(params_[coords_[i].parameter], u[i]); }

replay::ReplayConfig Problem::ConfigAt(const Eigen::VectorXd& u, int d) const {
  replay::ReplayConfig c = drives_[d].config;
  for (int i = 0; i < num_parameters(); ++i) {
    if (coords_[i].drive >= 0 && coords_[i].drive != d) continue;
    SetValue(params_[coords_[i].parameter].def, Value(u, i), &c);
  }
  if (static_cast<size_t>(d) < frozen_.size()) c.forced_gate = frozen_[d];
  return c;
}

void Problem::FreezeGate(const Evaluation& at) {
  frozen_.clear();
  for (size_t d = 0; d < drives_.size(); ++d) {
    const size_t G = drives_[d].drive->gnss.size();
    auto v = std::make_shared<std::vector<int8_t>>(2 * G, int8_t{-1});
    for (size_t k = 0; k < 2 * G && !at.slots.empty(); ++k) {
      (*v)[k] = at.slots[2 * static_cast<size_t>(gnss_offset_[d]) + k].outcome;
    }
    frozen_.push_back(std::move(v));
  }
}

void Problem::Rebase(const Eigen::VectorXd& u) {
  for (size_t d = 0; d < drives_.size(); ++d) drives_[d].config = ConfigAt(u, static_cast<int>(d));
}

std::shared_ptr<const replay::PrimaryOutput> PrimaryCache::Find(const io::Drive* drive, const std::string& key) {
  std::lock_guard<std::mutex> lock(mu_);
  for (auto& [d, entries] : drives_) {
    if (d != drive) continue;
    for (size_t i = 0; i < entries.size(); ++i) {
      if (entries[i].key != key) continue;
      std::rotate(entries.begin(), entries.begin() + static_cast<std::ptrdiff_t>(i),
                  entries.begin() + static_cast<std::ptrdiff_t>(i) + 1);  // most recent first
      ++hits_;
      return entries.front().out;
    }
  }
  ++misses_;
  return nullptr;
}

std::shared_ptr<replay::PrimaryOutput> PrimaryCache::Acquire() {
  std::lock_guard<std::mutex> lock(mu_);
  if (spare_.empty()) return std::make_shared<replay::PrimaryOutput>();
  auto out = std::move(spare_.back());
  spare_.pop_back();
  return out;
}

void PrimaryCache::Put(const io::Drive* drive, std::string key, std::shared_ptr<replay::PrimaryOutput> out) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = std::find_if(drives_.begin(), drives_.end(), [&](const auto& e) { return e.first == drive; });
  if (it == drives_.end()) it = drives_.insert(drives_.end(), {drive, {}});
  auto& entries = it->second;
  for (const Entry& e : entries) {
    if (e.key == key) return;  // a concurrent replay recorded the same output
  }
  entries.insert(entries.begin(), Entry{std::move(key), std::move(out)});
  if (entries.size() > kPerDrive) {
    // Recycle the evicted buffer unless a replay still reads it.
    if (entries.back().out.use_count() == 1 && spare_.size() < 2) spare_.push_back(std::move(entries.back().out));
    entries.pop_back();
  }
}

DrivePart EvaluateDrive(const DriveTask& task, const ObjectiveOptions& options, const replay::ReplayExecution& execution) {
  const auto t0 = std::chrono::steady_clock::now();
  DrivePart part;
  const int G = static_cast<int>(task.data->gnss.size());
  part.rows = Eigen::VectorXd::Zero(kRowsPerEpoch * static_cast<Eigen::Index>(G));
  if (task.with_slots) part.slots.assign(2 * static_cast<size_t>(G), SlotObservation{});
  const bool innov = options.kind != ObjectiveKind::kOutagePrediction;
  const bool logdet = options.kind == ObjectiveKind::kInnovationLikelihood;
  const bool outage = options.kind != ObjectiveKind::kInnovationLikelihood;
  replay::ReplayConfig cfg = task.config;
  cfg.record_series = false;
  replay::ReplayExecution ex = execution;
  std::shared_ptr<const replay::PrimaryOutput> hit;
  std::shared_ptr<replay::PrimaryOutput> fresh;
  std::string key;
  if (options.primary_cache) {
    key = replay::PrimaryKey(cfg);
    hit = options.primary_cache->Find(task.data, key);
    if (hit) {
      ex.primary_in = hit.get();
    } else {
      fresh = options.primary_cache->Acquire();
      ex.primary_out = fresh.get();
    }
  }
  auto r = replay::Replay(*task.data, cfg, task.reference, ex);
  if (r && fresh) options.primary_cache->Put(task.data, std::move(key), std::move(fresh));
  if (!r) {
    part.error = r.error().ToString();
    part.replay_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return part;
  }
  part.ok = true;
  for (const replay::InnovationRow& row : r->innovations) {
    const auto oc = static_cast<filter::UpdateOutcome>(row.outcome);
    if (oc == filter::UpdateOutcome::kSkipped) continue;
    // Every observation enters the objective, also those the filter's gate
    // rejected: otherwise a model that rejects more observations would
    // score better. Outliers are bounded instead: |L^-1 nu|^2 is capped at
    // outlier_d2_cap (a truncated Gaussian likelihood).
    const bool rejected = oc == filter::UpdateOutcome::kRejected;
    ++(rejected ? part.updates_rejected : part.updates_applied);
    if (row.epoch < 0 || row.epoch >= G) continue;
    if (row.kind == 1 && !options.use_velocity) continue;
    const double d2 = row.whitened.squaredNorm();
    const double cap = options.outlier_d2_cap;
    const Vec3 w = (cap > 0 && d2 > cap) ? Vec3(row.whitened * std::sqrt(cap / d2)) : row.whitened;
    if (innov) part.rows.segment<3>(6 * row.epoch + 3 * row.kind) = w;
    if (logdet) part.rows[6 * G + 2 * row.epoch + row.kind] = std::sqrt(std::max(0.0, row.log_det_S + kLogDetOffset));
    if (task.with_slots) {
      SlotObservation& s = part.slots[2 * static_cast<size_t>(row.epoch) + row.kind];
      s.present = true;
      s.outcome = static_cast<int8_t>(row.outcome);
      s.nu = row.nu;
      s.S = row.S;
    }
  }
  if (outage) {
    for (const replay::OutageSample& s : r->outage_samples) {
      if (s.epoch < 0 || s.epoch >= G) continue;
      part.rows.segment<3>(8 * G + 6 * s.epoch) = s.position_error_enu_m / options.outage_position_sigma_m;
      if (s.has_velocity && options.use_velocity) {
        part.rows.segment<3>(8 * G + 6 * s.epoch + 3) = s.velocity_error_enu_mps / options.outage_velocity_sigma_mps;
      }
    }
  }
  part.innovation_objective = r->innovation_objective;
  part.outage_ds_rms_m = r->outage_ds_rms_m;
  part.outage_ds_max_m = r->outage_ds_max_m;
  part.rms_position_innovation_m = r->rms_position_innovation_m;
  part.rms_velocity_innovation_mps = r->rms_velocity_innovation_mps;
  part.truth_outage_ds_rms_m = r->truth_outage_ds_rms_m;
  part.replay_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return part;
}

std::vector<DrivePart> EvaluateDrives(const std::vector<DriveTask>& tasks, const ObjectiveOptions& options) {
  std::vector<DrivePart> parts(tasks.size());
  const int T = std::max(1, std::min<int>(options.threads, static_cast<int>(tasks.size())));
  if (T == 1) {
    const replay::ReplayExecution ex{.primary_thread = options.threads >= 2 && tasks.size() == 1};
    for (size_t k = 0; k < tasks.size(); ++k) parts[k] = EvaluateDrive(tasks[k], options, ex);
    return parts;
  }
  // Static partition; each part depends only on its own task.
  std::vector<std::thread> workers;
  workers.reserve(T);
  for (int w = 0; w < T; ++w) {
    workers.emplace_back([&, w] {
      for (size_t k = static_cast<size_t>(w); k < tasks.size(); k += static_cast<size_t>(T)) {
        parts[k] = EvaluateDrive(tasks[k], options);
      }
    });
  }
  for (auto& t : workers) t.join();
  return parts;
}

Evaluation Problem::Evaluate(const Eigen::VectorXd& u, bool with_slots, int only_drive) const {
  return std::move(EvaluateMany({u}, with_slots, {only_drive}).front());
}

std::vector<Evaluation> Problem::EvaluateMany(const std::vector<Eigen::VectorXd>& points, bool with_slots,
                                              const std::vector<int>& only_drive) const {
  // Tasks: point i x drive d, in that order. Every process computes a task
  // with EvaluateDrive and the parts are merged below in drive order, so the
  // result does not depend on where (thread, rank) a task ran.
  std::vector<DriveTask> tasks;
  std::vector<size_t> first(points.size() + 1, 0);
  for (size_t i = 0; i < points.size(); ++i) {
    first[i] = tasks.size();
    const int only = i < only_drive.size() ? only_drive[i] : -1;
    for (size_t d = 0; d < drives_.size(); ++d) {
      // A partial evaluation (only_drive >= 0) leaves the other drives' slots at
      // 0: used by Jacobian() for per-drive coordinates, which cannot change
      // them (their difference quotient is exactly 0 either way).
      if (only >= 0 && static_cast<int>(d) != only) continue;
      DriveTask t;
      t.drive = static_cast<int>(d);
      t.data = drives_[d].drive;
      t.reference = drives_[d].reference;
      t.config = ConfigAt(points[i], static_cast<int>(d));
      t.with_slots = with_slots;
      tasks.push_back(std::move(t));
    }
  }
  first[points.size()] = tasks.size();
  std::vector<DrivePart> parts;
  if (options_.evaluator && *options_.evaluator) {
    parts = (*options_.evaluator)(tasks, options_);
    if (parts.size() != tasks.size()) {
      parts.assign(tasks.size(), DrivePart{});
      for (auto& p : parts) p.error = "evaluator returned a wrong number of results";
    }
  } else {
    parts = EvaluateDrives(tasks, options_);
  }
  std::vector<Evaluation> out(points.size());
  double seconds = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const Eigen::VectorXd& u = points[i];
    Evaluation& e = out[i];
    e.ok = true;
    e.residuals = Eigen::VectorXd::Zero(num_residuals_);
    if (with_slots) e.slots.assign(2 * static_cast<size_t>(num_innov_groups_), SlotObservation{});
    for (size_t k = first[i]; k < first[i + 1]; ++k) {
      DrivePart& p = parts[k];
      seconds += p.replay_seconds;
      if (!e.ok) continue;
      const int d = tasks[k].drive;
      if (!p.ok) {
        e.ok = false;
        e.error = drives_[d].name + ": " + p.error;
        continue;
      }
      const Eigen::Index G = static_cast<Eigen::Index>(drives_[d].drive->gnss.size());
      if (p.rows.size() != kRowsPerEpoch * G || (with_slots && p.slots.size() != 2 * static_cast<size_t>(G))) {
        e.ok = false;
        e.error = drives_[d].name + ": evaluation result of the wrong size";
        continue;
      }
      e.residuals.segment(kRowsPerEpoch * static_cast<Eigen::Index>(gnss_offset_[d]), kRowsPerEpoch * G) = p.rows;
      if (with_slots) std::copy(p.slots.begin(), p.slots.end(), e.slots.begin() + 2 * static_cast<std::ptrdiff_t>(gnss_offset_[d]));
      e.updates_rejected += p.updates_rejected;
      e.updates_applied += p.updates_applied;
      e.innovation_objective.push_back(p.innovation_objective);
      e.outage_ds_rms_m.push_back(p.outage_ds_rms_m);
      e.outage_ds_max_m.push_back(p.outage_ds_max_m);
      e.rms_position_innovation_m.push_back(p.rms_position_innovation_m);
      e.rms_velocity_innovation_mps.push_back(p.rms_velocity_innovation_mps);
      e.truth_outage_ds_rms_m.push_back(p.truth_outage_ds_rms_m);
    }
    int row = kRowsPerEpoch * num_innov_groups_;
    for (int c = 0; c < num_parameters(); ++c) {
      const Parameter& q = params_[coords_[c].parameter];
      if (!q.prior) continue;
      e.residuals[row++] = (u[c] - ToSolver(q, q.prior->value)) / SolverSigmaOfPrior(q);
    }
    e.objective = e.ok ? e.residuals.squaredNorm() : std::numeric_limits<double>::infinity();
  }
  evaluations_->fetch_add(static_cast<int64_t>(points.size()));
  replay_ns_->fetch_add(static_cast<int64_t>(seconds * 1e9));
  return out;
}

int Problem::SlotDrive(size_t k) const {
  const int group = static_cast<int>(k / 2);
  int d = 0;
  while (d + 1 < static_cast<int>(gnss_offset_.size()) && gnss_offset_[d + 1] <= group) ++d;
  return d;
}

Status Problem::Jacobian(const Eigen::VectorXd& u, double step, Eigen::MatrixXd* J, std::vector<Evaluation>* plus,
                         std::vector<Evaluation>* minus, Eigen::VectorXd* h_out) const {
  const int n = num_parameters();
  const Eigen::VectorXd lo = LowerBounds(), hi = UpperBounds();
  std::vector<Eigen::VectorXd> pts;
  std::vector<int> only;
  pts.reserve(2 * static_cast<size_t>(n));
  Eigen::VectorXd h(n);
  for (int i = 0; i < n; ++i) {
    h[i] = step * std::max(1.0, std::abs(u[i]));
    // Keep both points inside the bounds (symmetric step, shrunk if needed).
    h[i] = std::max(std::min({h[i], hi[i] - u[i], u[i] - lo[i]}), 1e-3 * h[i]);
    Eigen::VectorXd a = u, b = u;
    a[i] += h[i];
    b[i] -= h[i];
    pts.push_back(a);
    pts.push_back(b);
    only.insert(only.end(), 2, coords_[i].drive);  // a per-drive coordinate moves only its drive
  }
  const bool slots = plus != nullptr || minus != nullptr;
  std::vector<Evaluation> ev = EvaluateMany(pts, slots, only);
  J->resize(num_residuals_, n);
  for (int i = 0; i < n; ++i) {
    const Evaluation& a = ev[2 * i];
    const Evaluation& b = ev[2 * i + 1];
    if (!a.ok || !b.ok) {
      return Error{ErrorCode::kNumerical, "identify", 0, coords_[i].label,
                   "replay failed while differentiating: " + (a.ok ? b.error : a.error)};
    }
    J->col(i) = (a.residuals - b.residuals) / (2.0 * h[i]);
  }
  if (plus != nullptr || minus != nullptr) {
    if (plus) plus->clear();
    if (minus) minus->clear();
    for (int i = 0; i < n; ++i) {
      if (plus) plus->push_back(std::move(ev[2 * i]));
      if (minus) minus->push_back(std::move(ev[2 * i + 1]));
    }
  }
  if (h_out) *h_out = h;
  return {};
}

Status Problem::ForwardJacobian(const Eigen::VectorXd& u, double step, const Evaluation& at, Eigen::MatrixXd* J,
                                std::vector<Evaluation>* plus, Eigen::VectorXd* h_out) const {
  const int n = num_parameters();
  if (!at.ok) return Error{ErrorCode::kNumerical, "identify", 0, "jacobian", "replay failed at the base point: " + at.error};
  if (at.residuals.size() != num_residuals_ || (plus != nullptr && at.slots.size() != 2 * static_cast<size_t>(num_innov_groups_))) {
    return Error{ErrorCode::kBadUsage, "identify", 0, "jacobian", "base evaluation of the wrong size (slots needed)"};
  }
  const Eigen::VectorXd lo = LowerBounds(), hi = UpperBounds();
  std::vector<Eigen::VectorXd> pts;
  std::vector<int> only;
  pts.reserve(static_cast<size_t>(n));
  Eigen::VectorXd h(n);
  for (int i = 0; i < n; ++i) {
    const double h0 = step * std::max(1.0, std::abs(u[i]));
    // Forward where there is room, else backward; shrunk (as in Jacobian) if neither side has it.
    if (hi[i] - u[i] >= h0) h[i] = h0;
    else if (u[i] - lo[i] >= h0) h[i] = -h0;
    else h[i] = hi[i] - u[i] >= u[i] - lo[i] ? std::max(hi[i] - u[i], 1e-3 * h0) : -std::max(u[i] - lo[i], 1e-3 * h0);
    Eigen::VectorXd a = u;
    a[i] += h[i];
    pts.push_back(std::move(a));
    only.push_back(coords_[i].drive);  // a per-drive coordinate moves only its drive
  }
  std::vector<Evaluation> ev = EvaluateMany(pts, plus != nullptr, only);
  J->resize(num_residuals_, n);
  for (int i = 0; i < n; ++i) {
    const Evaluation& a = ev[static_cast<size_t>(i)];
    if (!a.ok) {
      return Error{ErrorCode::kNumerical, "identify", 0, coords_[i].label, "replay failed while differentiating: " + a.error};
    }
    if (coords_[i].drive < 0) {
      J->col(i) = (a.residuals - at.residuals) / h[i];
    } else {
      // A partial evaluation leaves the other drives' rows at 0: their
      // derivative is exactly 0, not -r(u) / h.
      J->col(i).setZero();
      const int d = coords_[i].drive;
      const Eigen::Index G = static_cast<Eigen::Index>(drives_[d].drive->gnss.size());
      const Eigen::Index r0 = kRowsPerEpoch * static_cast<Eigen::Index>(gnss_offset_[d]);
      J->col(i).segment(r0, kRowsPerEpoch * G) =
          (a.residuals.segment(r0, kRowsPerEpoch * G) - at.residuals.segment(r0, kRowsPerEpoch * G)) / h[i];
      const Eigen::Index pr = kRowsPerEpoch * static_cast<Eigen::Index>(num_innov_groups_);
      J->col(i).tail(num_residuals_ - pr) = (a.residuals.tail(num_residuals_ - pr) - at.residuals.tail(num_residuals_ - pr)) / h[i];
    }
  }
  if (plus != nullptr) *plus = std::move(ev);
  if (h_out) *h_out = h;
  return {};
}

Status Problem::Differentiate(Differences scheme, const Eigen::VectorXd& u, double step, const Evaluation& at,
                              Eigen::MatrixXd* J, std::vector<Evaluation>* plus, std::vector<Evaluation>* minus,
                              Eigen::VectorXd* h_out) const {
  if (scheme == Differences::kCentral) return Jacobian(u, step, J, plus, minus, h_out);
  if (minus != nullptr) minus->clear();
  return ForwardJacobian(u, step, at, J, plus, h_out);
}

Eigen::MatrixXd LikelihoodFisherInformation(const Problem& p, const Evaluation& at, const std::vector<Evaluation>& plus,
                                            const std::vector<Evaluation>& minus, const Eigen::VectorXd& h,
                                            int hac_lag_epochs, Eigen::MatrixXd* score_covariance) {
  const int n = p.num_parameters();
  // Forward differences (ForwardJacobian) when no minus evaluations are given:
  // the base point takes their place and the quotient is over h, not 2h.
  const bool forward = minus.empty();
  auto lower_slot = [&](int i, size_t k) -> const SlotObservation& { return forward ? at.slots[k] : minus[i].slots[k]; };
  const double span = forward ? 1.0 : 2.0;
  Eigen::MatrixXd I = Eigen::MatrixXd::Zero(n, n);
  // Score of each GNSS epoch (position + velocity slot), for the sandwich.
  Eigen::MatrixXd scores;
  if (score_covariance != nullptr) scores = Eigen::MatrixXd::Zero(n, static_cast<Eigen::Index>(at.slots.size() / 2));
  std::vector<Vec3> dnu(n);
  std::vector<Mat3> SinvdS(n);
  for (size_t k = 0; k < at.slots.size(); ++k) {
    // Applied updates only: a rejected (capped) observation carries no information.
    if (!at.slots[k].present || at.slots[k].outcome == static_cast<int8_t>(filter::UpdateOutcome::kRejected)) continue;
    // A per-drive coordinate of another drive cannot move this slot: its
    // derivative is 0 (Jacobian() did not replay this drive for it).
    const int slot_drive = p.SlotDrive(k);
    auto moves = [&](int i) { return p.coordinates()[i].drive < 0 || p.coordinates()[i].drive == slot_drive; };
    bool all = true;
    for (int i = 0; i < n && all; ++i) all = !moves(i) || (plus[i].slots[k].present && lower_slot(i, k).present);
    if (!all) continue;  // slot gated differently at a perturbed point: left out
    const Eigen::LLT<Mat3> llt(at.slots[k].S);
    if (llt.info() != Eigen::Success) continue;
    for (int i = 0; i < n; ++i) {
      if (!moves(i)) {
        dnu[i].setZero();
        SinvdS[i].setZero();
        continue;
      }
      dnu[i] = (plus[i].slots[k].nu - lower_slot(i, k).nu) / (span * h[i]);
      SinvdS[i] = llt.solve(Mat3((plus[i].slots[k].S - lower_slot(i, k).S) / (span * h[i])));
    }
    if (score_covariance != nullptr) {
      // s_i = -d/du_i (nu' S^-1 nu + ln det S) / 2
      //     = -dnu_i' S^-1 nu + nu' S^-1 dS_i S^-1 nu / 2 - tr(S^-1 dS_i) / 2.
      const Vec3& nu = at.slots[k].nu;
      const Vec3 Sinv_nu = llt.solve(nu);
      for (int i = 0; i < n; ++i) {
        scores(i, static_cast<Eigen::Index>(k / 2)) +=
            -dnu[i].dot(Sinv_nu) + 0.5 * Sinv_nu.dot(SinvdS[i] * nu) - 0.5 * SinvdS[i].trace();
      }
    }
    for (int i = 0; i < n; ++i) {
      const Vec3 Sinv_dnu_i = llt.solve(dnu[i]);
      for (int j = i; j < n; ++j) {
        const double v = dnu[j].dot(Sinv_dnu_i) + 0.5 * (SinvdS[i] * SinvdS[j]).trace();
        I(i, j) += v;
        if (j != i) I(j, i) += v;
      }
    }
  }
  if (score_covariance != nullptr) {
    // Newey-West (Bartlett-weighted) covariance of the epoch scores within
    // each drive: sum_e s_e s_e' + sum_{l=1..L} (1 - l/(L+1)) (s_e s_e+l' + s_e+l s_e').
    // With the right model the innovations are white and it estimates the
    // Fisher information; errors the model does not have (time-correlated
    // residuals) make it larger, and the sandwich covariance then widens.
    Eigen::MatrixXd B = Eigen::MatrixXd::Zero(n, n);
    const Eigen::Index E = scores.cols();
    const int L = std::max(0, hac_lag_epochs);
    for (Eigen::Index e = 0; e < E; ++e) {
      B.noalias() += scores.col(e) * scores.col(e).transpose();
      const int d = p.SlotDrive(2 * static_cast<size_t>(e));
      for (int l = 1; l <= L && e + l < E; ++l) {
        if (p.SlotDrive(2 * static_cast<size_t>(e + l)) != d) break;
        const double w = 1.0 - static_cast<double>(l) / static_cast<double>(L + 1);
        const Eigen::MatrixXd c = w * scores.col(e) * scores.col(e + l).transpose();
        B += c + c.transpose();
      }
    }
    *score_covariance = B;
  }
  for (int i = 0; i < n; ++i) {
    const Parameter& q = p.parameters()[p.coordinates()[i].parameter];
    if (q.prior) I(i, i) += 1.0 / std::pow(SolverSigmaOfPrior(q), 2);
  }
  return I;
}

Eigen::MatrixXd GaussNewtonInformation(const Eigen::MatrixXd& J) { return J.transpose() * J; }

namespace {
// Derived quantities of a posterior from its joint covariance: the covariance
// of the written calibration, sigmas, gains, correlations.
void FinishPosterior(const Problem& p, const Eigen::VectorXd& u, Posterior* out) {
  Posterior& post = *out;
  const int n = p.num_parameters();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  // Held coordinates are marginalized, not conditioned on: the covariance of
  // the estimated ones is the joint one, so a held parameter's uncertainty
  // (its prior, tightened by whatever the data say) is in the sigma of every
  // parameter it correlates with. The written value of a held coordinate is
  // its factory value, as uncertain as its prior.
  post.covariance_u = post.joint_covariance_u;
  for (int i = 0; i < n; ++i) {
    if (!post.held[i] || !std::isfinite(post.prior_sigma_u[i])) continue;
    post.covariance_u.row(i).setZero();
    post.covariance_u.col(i).setZero();
    post.covariance_u(i, i) = post.prior_sigma_u[i] * post.prior_sigma_u[i];
  }
  post.sigma.resize(n);
  post.joint_sigma.resize(n);
  post.information_gain.resize(n);
  post.correlation = Eigen::MatrixXd::Identity(n, n);
  for (int i = 0; i < n; ++i) {
    const double dv = ValuePerSolverUnit(p.parameters()[p.coordinates()[i].parameter], u[i]);
    const double su = std::sqrt(std::max(0.0, post.covariance_u(i, i)));
    const double sj = std::sqrt(std::max(0.0, post.joint_covariance_u(i, i)));
    post.sigma[i] = post.determined[i] || post.held[i] ? su * dv : kInf;
    post.joint_sigma[i] = post.determined[i] ? sj * dv : kInf;
    // Gain: prior sigma over the joint posterior sigma (for a held
    // coordinate: what the data would give it).
    post.information_gain[i] = post.determined[i] && sj > 0 ? post.prior_sigma_u[i] / sj : 0.0;
  }
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double d = std::sqrt(post.covariance_u(i, i) * post.covariance_u(j, j));
      post.correlation(i, j) = (i == j) ? 1.0 : (d > 0 ? post.covariance_u(i, j) / d : 0.0);
    }
  }
}
}  // namespace

Posterior MakePosterior(const Problem& p, const Eigen::VectorXd& u, const Eigen::MatrixXd& information,
                        const std::vector<bool>& held, double rel_tol, const Eigen::MatrixXd* score_covariance) {
  const int n = p.num_parameters();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  Posterior post;
  post.information = 0.5 * (information + information.transpose());
  post.held = held;
  post.held.resize(n, false);
  post.prior_sigma_u = Eigen::VectorXd::Constant(n, kInf);
  for (int i = 0; i < n; ++i) {
    const Parameter& q = p.parameters()[p.coordinates()[i].parameter];
    if (q.prior) post.prior_sigma_u[i] = SolverSigmaOfPrior(q);
  }
  // Joint posterior (Laplace): inverse of data + prior information, after
  // Jacobi scaling so that parameters of very different magnitudes do not
  // look singular. With a proper prior on every coordinate it is positive
  // definite; only a coordinate without a prior can sit in a numerically
  // singular direction (then its sigma is +inf, never a number).
  Eigen::VectorXd dscale(n);
  for (int i = 0; i < n; ++i) dscale[i] = post.information(i, i) > 0 ? 1.0 / std::sqrt(post.information(i, i)) : 1.0;
  const Eigen::MatrixXd B = dscale.asDiagonal() * post.information * dscale.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(B);
  const Eigen::VectorXd ev = es.eigenvalues();
  const double emax = std::max(ev.maxCoeff(), 0.0);
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(n);
  post.rank = 0;
  post.determined.assign(n, true);
  double emin_kept = emax;
  for (int k = 0; k < n; ++k) {
    if (emax > 0 && ev[k] > rel_tol * emax) {
      inv[k] = 1.0 / ev[k];
      ++post.rank;
      emin_kept = std::min(emin_kept, ev[k]);
    } else {
      for (int i = 0; i < n; ++i) {
        if (es.eigenvectors()(i, k) * es.eigenvectors()(i, k) > 1e-6) post.determined[i] = false;
      }
    }
  }
  for (int i = 0; i < n; ++i) {
    if (post.information(i, i) <= 0) post.determined[i] = false;
  }
  post.condition_number = post.rank > 0 ? emax / emin_kept : kInf;
  post.joint_covariance_u =
      dscale.asDiagonal() * (es.eigenvectors() * inv.asDiagonal() * es.eigenvectors().transpose()) * dscale.asDiagonal();
  if (score_covariance != nullptr && score_covariance->rows() == n) {
    // Sandwich (Huber 1967; White 1982), with the prior's own score variance:
    //   C = (A + P^-1)^-1 (B + P^-1) (A + P^-1)^-1,
    // A the expected Fisher information, B the observed covariance of the
    // scores. It equals the Laplace covariance when B = A and is honest when
    // the model is not (Freedman 2006). The larger of the two is kept per
    // coordinate, so that sampling noise in B never makes a sigma smaller.
    Eigen::MatrixXd Bp = *score_covariance;
    for (int i = 0; i < n; ++i) {
      if (std::isfinite(post.prior_sigma_u[i])) Bp(i, i) += 1.0 / (post.prior_sigma_u[i] * post.prior_sigma_u[i]);
    }
    const Eigen::MatrixXd Cs = post.joint_covariance_u * (0.5 * (Bp + Bp.transpose())) * post.joint_covariance_u;
    post.model_error_factor = Eigen::VectorXd::Ones(n);
    Eigen::VectorXd scale = Eigen::VectorXd::Ones(n);
    for (int i = 0; i < n; ++i) {
      const double cf = post.joint_covariance_u(i, i);
      if (cf > 0 && Cs(i, i) > cf) scale[i] = std::sqrt(Cs(i, i) / cf);
      post.model_error_factor[i] = cf > 0 ? std::sqrt(std::max(0.0, Cs(i, i)) / cf) : 1.0;
    }
    // Widen the Laplace covariance by the per-coordinate factors (a congruence
    // with a diagonal matrix keeps it positive semi-definite and keeps the
    // Laplace correlations).
    post.joint_covariance_u = scale.asDiagonal() * post.joint_covariance_u * scale.asDiagonal();
  }

  FinishPosterior(p, u, &post);
  return post;
}


}  // namespace sinsid::ident
