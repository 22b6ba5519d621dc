// Replay cost per IMU sample (issue 16), 15 / 21 / 33 states, covariance at
// 10 Hz, the demo unit's calibration and noise model (datasets/demo/
// replay-config.json):
//   100 Hz: datasets/bench/car-30min-100hz.json, seed 1 (1836 s, 183 598 samples);
//   1 kHz:  the demo drive, datasets/demo/scenario.json (2702 s, 2 701 980 samples).
// In process: replay::Replay as an identification calls it (one thread, no
// output rows). Through the CLI: `sinsid replay DRIVE --config C -o DIR
// --force`, end to end (process start, load and checks of the .sdrv,
// replay with primary processing on the second core, every output file).
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>

#include "sinsid/io/drive_file.hpp"
#include "sinsid/replay/replay.hpp"
#include "sinsid/sim/simulator.hpp"

#ifndef SINSID_SOURCE_DIR
#define SINSID_SOURCE_DIR "."
#endif
#ifndef SINSID_CLI
#define SINSID_CLI "sinsid"
#endif

extern char** environ;

namespace {

using namespace sinsid;
namespace fs = std::filesystem;

const std::string kSource = SINSID_SOURCE_DIR;

const io::Drive& BenchDrive(int rate_hz) {
  static std::map<int, io::Drive> cache;
  auto it = cache.find(rate_hz);
  if (it != cache.end()) return it->second;
  const std::string scenario =
      kSource + (rate_hz == 100 ? "/datasets/bench/car-30min-100hz.json" : "/datasets/demo/scenario.json");
  auto sc = sim::LoadScenarioFile(scenario);
  if (!sc) throw std::runtime_error(sc.error().ToString());
  if (rate_hz == 100) sc->seed = 1;
  auto r = sim::Simulate(*sc);
  if (!r) throw std::runtime_error(r.error().ToString());
  return cache.emplace(rate_hz, std::move(r->drive)).first->second;
}

nlohmann::json ConfigJson(int states) {
  std::ifstream in(kSource + "/datasets/demo/replay-config.json");
  nlohmann::json j = nlohmann::json::parse(in);
  j["states"] = states;
  return j;
}

void SetCounters(benchmark::State& state, const io::Drive& d) {
  state.counters["ns_per_imu_sample"] = benchmark::Counter(
      static_cast<double>(d.imu.records.size()) * 1e-9, benchmark::Counter::kIsIterationInvariantRate |
                                                           benchmark::Counter::kInvert);
}

void InProcess(benchmark::State& state, int rate_hz, int states) {
  const io::Drive& d = BenchDrive(rate_hz);
  auto c = replay::ReplayConfigFromJson(ConfigJson(states), "bench");
  if (!c) throw std::runtime_error(c.error().ToString());
  c->record_series = false;  // as an identification's evaluation
  for (auto _ : state) {
    auto r = replay::Replay(d, *c);
    if (!r) {
      state.SkipWithError(r.error().ToString().c_str());
      break;
    }
    benchmark::DoNotOptimize(r->innovation_objective);
  }
  SetCounters(state, d);
}

// The .sdrv and config files of the CLI cases, written once per process.
fs::path CliInputs(int rate_hz, int states) {
  // Removed at exit with everything the runs wrote (about 0.3 GB).
  struct ScratchDir {
    fs::path path = fs::temp_directory_path() / ("sinsid_bench_cli_" + std::to_string(::getpid()));
    ~ScratchDir() {
      std::error_code ec;
      fs::remove_all(path, ec);
    }
  };
  static const ScratchDir scratch;
  const fs::path& dir = scratch.path;
  fs::create_directories(dir);
  const fs::path drive = dir / ("drive" + std::to_string(rate_hz) + ".sdrv");
  if (!fs::exists(drive)) {
    if (Status s = io::WriteDriveFile(BenchDrive(rate_hz), drive.string(), true); !s)
      throw std::runtime_error(s.error().ToString());
  }
  const fs::path cfg = dir / ("config" + std::to_string(states) + ".json");
  if (!fs::exists(cfg)) std::ofstream(cfg) << ConfigJson(states).dump(1);
  return dir;
}

void Cli(benchmark::State& state, int rate_hz, int states) {
  const fs::path dir = CliInputs(rate_hz, states);
  const std::string drive = (dir / ("drive" + std::to_string(rate_hz) + ".sdrv")).string();
  const std::string cfg = (dir / ("config" + std::to_string(states) + ".json")).string();
  const std::string out = (dir / ("out" + std::to_string(rate_hz) + "_" + std::to_string(states))).string();
  std::vector<std::string> args = {SINSID_CLI, "replay", drive, "--config", cfg, "-o", out, "--force"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);  // the CLI's progress line
  for (auto _ : state) {
    pid_t pid = 0;
    if (posix_spawn(&pid, SINSID_CLI, &fa, nullptr, argv.data(), environ) != 0) {
      state.SkipWithError("cannot start " SINSID_CLI);
      break;
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
      state.SkipWithError("sinsid replay failed");
      break;
    }
  }
  posix_spawn_file_actions_destroy(&fa);
  SetCounters(state, BenchDrive(rate_hz));
}

void BM_ReplayPerSample_InProcess(benchmark::State& s) { InProcess(s, static_cast<int>(s.range(0)), static_cast<int>(s.range(1))); }
void BM_ReplayPerSample_Cli(benchmark::State& s) { Cli(s, static_cast<int>(s.range(0)), static_cast<int>(s.range(1))); }

BENCHMARK(BM_ReplayPerSample_InProcess)
    ->ArgNames({"hz", "states"})
    ->ArgsProduct({{100, 1000}, {15, 21, 33}})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);
BENCHMARK(BM_ReplayPerSample_Cli)
    ->ArgNames({"hz", "states"})
    ->ArgsProduct({{100, 1000}, {15, 21, 33}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(2.0);

}  // namespace
