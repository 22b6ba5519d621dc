// Identification cost on a 30-minute 1 kHz drive (the demo scenario cut to
// its first 1800 s): one replay evaluation of the objective, one
// central-difference Jacobian of 16 parameters (32 replays on 2 threads), and
// the whole default workflow of `sinsid identify` (16 parameters).
#include <benchmark/benchmark.h>

#include <fstream>
#include <stdexcept>

#include "sinsid/ident/problem.hpp"
#include "sinsid/replay/replay.hpp"
#include "sinsid/sim/simulator.hpp"
#include "sinsid/solvers/workflow.hpp"

#ifndef SINSID_SOURCE_DIR
#define SINSID_SOURCE_DIR "."
#endif

namespace {

using namespace sinsid;

const io::Drive& Drive30Min() {
  static const io::Drive d = [] {
    auto sc = sim::LoadScenarioFile(std::string(SINSID_SOURCE_DIR) + "/datasets/demo/scenario.json");
    if (!sc) throw std::runtime_error(sc.error().ToString());
    auto r = sim::Simulate(*sc);
    if (!r) throw std::runtime_error(r.error().ToString());
    io::Drive out = std::move(r->drive);
    const TimeNs end = out.imu.records.front().t_ns + SToNs(1800.0);
    size_t n = 0;
    while (n < out.imu.records.size() && out.imu.records[n].t_ns < end) ++n;
    out.imu.records.resize(n);
    if (!out.imu.temperature.empty()) out.imu.temperature.resize(n);
    if (!out.imu.status.empty()) out.imu.status.resize(n);
    while (!out.gnss.empty() && out.gnss.back().t_ns >= end) out.gnss.pop_back();
    return out;
  }();
  return d;
}

std::vector<ident::Parameter> Default16(const replay::ReplayConfig& c) {
  auto names = ident::ExpandParameterList("gm,biases,scale_factors");
  auto p = ident::BindParameters(*names, c);
  if (!p) throw std::runtime_error(p.error().ToString());
  return *p;
}

ident::Problem MakeProblem(ident::ObjectiveKind kind) {
  replay::ReplayConfig c;
  ident::DriveCase dc{"demo-30min", &Drive30Min(), c, nullptr};
  ident::ObjectiveOptions o;
  o.kind = kind;
  o.threads = 2;
  auto p = ident::Problem::Create({dc}, Default16(c), o);
  if (!p) throw std::runtime_error(p.error().ToString());
  return std::move(*p);
}

// The workflow timed per iteration: replays per run and the replays' share of both cores.
void RunWorkflow(benchmark::State& state, const std::vector<ident::DriveCase>& cases,
                 const std::vector<ident::Parameter>& params, const solvers::IdentifyOptions& o) {
  double replay_s = 0, wall_s = 0;
  int64_t evals = 0;
  for (auto _ : state) {
    auto r = solvers::Identify(cases, {}, params, o);
    if (!r) {
      state.SkipWithError(r.error().ToString().c_str());
      break;
    }
    replay_s += r->replay_s;
    wall_s += r->wall_s;
    evals += r->evaluations;
  }
  state.counters["replays"] = benchmark::Counter(static_cast<double>(evals), benchmark::Counter::kAvgIterations);
  state.counters["replay_cpu_share_of_2_cores"] = wall_s > 0 ? replay_s / (2.0 * wall_s) : 0.0;
}

void BM_Ident30min_ObjectiveEvaluation(benchmark::State& state) {
  const ident::Problem p = MakeProblem(ident::ObjectiveKind::kInnovationLikelihood);
  const Eigen::VectorXd u = p.StartPoint();
  for (auto _ : state) {
    auto e = p.Evaluate(u);
    benchmark::DoNotOptimize(e.objective);
  }
}

void BM_Ident30min_Jacobian16(benchmark::State& state) {
  const ident::Problem p = MakeProblem(ident::ObjectiveKind::kResidualLeastSquares);
  const Eigen::VectorXd u = p.StartPoint();
  Eigen::MatrixXd J;
  for (auto _ : state) {
    if (!p.Jacobian(u, 1e-3, &J).ok()) state.SkipWithError("jacobian failed");
    benchmark::DoNotOptimize(J.data());
  }
  state.counters["replays_per_s"] =
      benchmark::Counter(2.0 * p.num_parameters(), benchmark::Counter::kIsIterationInvariantRate);
}

// The default workflow (NLopt on the 4 GM parameters, Ceres on 12 biases and
// scale factors, one round) from the paper's mis-tuned model.
void BM_Ident30min_Workflow16(benchmark::State& state) {
  replay::ReplayConfig c;
  c.filter.gyro_bias = filter::GaussMarkov3::FromTau(Vec3::Constant(0.2 * kDegPerHToRadPerS), Vec3::Constant(3000.0));
  c.filter.accel_bias = filter::GaussMarkov3::FromTau(Vec3::Constant(100 * kUgToMps2), Vec3::Constant(120.0));
  ident::DriveCase dc{"demo-30min", &Drive30Min(), c, nullptr};
  solvers::IdentifyOptions o;
  o.max_rounds = 1;
  o.nlopt.max_evaluations = 40;
  o.ceres.max_iterations = 5;
  RunWorkflow(state, {dc}, Default16(c), o);
}

// The five-drive set of issue 16: datasets/bench/car-30min-100hz.json with
// seeds 1-5 (5 x 1836 s at 100 Hz, 2.55 h), as `sinsid simulate --seed K`
// makes it; the default workflow (solvers::Identify, 2 threads) over
// gm,biases,scale_factors (16 parameters) from the demo's mis-tuned start,
// with forward (arg 0, the default) or central (arg 1) differences.
const std::vector<io::Drive>& FiveDrives() {
  static const std::vector<io::Drive> v = [] {
    std::vector<io::Drive> out;
    for (uint64_t seed = 1; seed <= 5; ++seed) {
      auto sc = sim::LoadScenarioFile(std::string(SINSID_SOURCE_DIR) + "/datasets/bench/car-30min-100hz.json");
      if (!sc) throw std::runtime_error(sc.error().ToString());
      sc->seed = seed;
      auto r = sim::Simulate(*sc);
      if (!r) throw std::runtime_error(r.error().ToString());
      out.push_back(std::move(r->drive));
    }
    return out;
  }();
  return v;
}

void BM_IdentFiveDrives_Workflow16(benchmark::State& state) {
  std::ifstream in(std::string(SINSID_SOURCE_DIR) + "/datasets/demo/replay-config-mistuned.json");
  auto c = replay::ReplayConfigFromJson(nlohmann::json::parse(in), "mistuned");
  if (!c) throw std::runtime_error(c.error().ToString());
  std::vector<ident::DriveCase> cases;
  for (size_t k = 0; k < FiveDrives().size(); ++k) {
    cases.push_back({"car" + std::to_string(k + 1), &FiveDrives()[k], *c, nullptr});
  }
  solvers::IdentifyOptions o;
  o.differences = state.range(0) == 0 ? ident::Differences::kForward : ident::Differences::kCentral;
  o.objective_options.threads = 2;
  RunWorkflow(state, cases, Default16(*c), o);
}

}  // namespace

BENCHMARK(BM_IdentFiveDrives_Workflow16)->ArgName("central")->Arg(0)->Arg(1)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);
BENCHMARK(BM_Ident30min_ObjectiveEvaluation)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_Ident30min_Jacobian16)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);
BENCHMARK(BM_Ident30min_Workflow16)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
