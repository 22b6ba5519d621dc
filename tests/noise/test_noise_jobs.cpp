// The library jobs behind `sinsid allan` and `sinsid calibrate-static` (also
// run by `sinsid serve`), driven through their JSON requests on small
// simulated data: outputs written, existing files kept without force, unknown
// keys and wrong types named, an implausible calibration names its flag.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "sinsid/noise/allan_job.hpp"
#include "sinsid/noise/static_calibration_job.hpp"

using namespace sinsid;
using namespace sinsid::noise;
namespace fs = std::filesystem;

namespace {

fs::path Scratch(const std::string& name) {
  const fs::path d = fs::path(SINSID_BINARY_DIR) / "test_scratch" / "noise_jobs" / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

nlohmann::json ReadJson(const fs::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

// 100 Hz, 200 s: gyro x white noise + a first-order Gauss-Markov process,
// accelerometer x white noise around 9.81.
void WriteStaticCsv(const fs::path& p) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> nd(0.0, 1.0);
  const double phi = std::exp(-0.01 / 20.0), drive = std::sqrt(1.0 - phi * phi);
  double gm = 0.0;
  std::FILE* f = std::fopen(p.c_str(), "w");
  ASSERT_NE(f, nullptr);
  std::fprintf(f, "gyro_x,acc_x\n");
  for (int k = 0; k < 20000; ++k) {
    gm = phi * gm + 3e-5 * drive * nd(rng);
    std::fprintf(f, "%.9g,%.9g\n", 2e-4 * nd(rng) + gm, 9.81 + 2e-3 * nd(rng));
  }
  std::fclose(f);
}

// imu_tk-style multi-position record in SI units: 10 s static, then 12 x
// (1.5 s rotation about a random body axis, 3 s static), 100 Hz.
void WriteMultiPosition(const fs::path& acc_path, const fs::path& gyro_path) {
  const double g = 9.81744, dt = 0.01, t_init = 10.0, t_m = 1.5, t_s = 3.0;
  const int n_motion = 12;
  const Eigen::Matrix3d Ka = (Eigen::Matrix3d() << 1.004, 0.003, -0.009, 0.0, 0.994, 0.02, 0.0, 0.0, 1.003).finished();
  const Eigen::Matrix3d Kg = (Eigen::Matrix3d() << 1.01, 0.006, 0.001, 0.008, 0.995, -0.02, 0.015, -0.0025, 1.008).finished();
  const Eigen::Vector3d ba(0.03, -0.02, 0.05), bg(0.002, -0.003, 0.001);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> nd(0.0, 1.0);
  std::uniform_real_distribution<double> ud(0.0, 1.0);
  std::vector<Eigen::Vector3d> axis;
  std::vector<double> angle;
  std::vector<Eigen::Matrix3d> pose{Eigen::Matrix3d::Identity()};
  for (int j = 0; j < n_motion; ++j) {
    axis.push_back(Eigen::Vector3d(nd(rng), nd(rng), nd(rng)).normalized());
    angle.push_back(1.2 + ud(rng));
    pose.push_back(pose.back() * Eigen::AngleAxisd(angle.back(), axis.back()).toRotationMatrix());
  }
  std::FILE* fa = std::fopen(acc_path.c_str(), "w");
  std::FILE* fg = std::fopen(gyro_path.c_str(), "w");
  ASSERT_NE(fa, nullptr);
  ASSERT_NE(fg, nullptr);
  const double t_end = t_init + n_motion * (t_m + t_s);
  for (int k = 0;; ++k) {
    const double t = 0.01 + dt * k;
    if (t > t_end) break;
    Eigen::Matrix3d R = pose[0];
    Eigen::Vector3d w = Eigen::Vector3d::Zero();
    if (t >= t_init) {
      const int j = std::min(static_cast<int>((t - t_init) / (t_m + t_s)), n_motion - 1);
      const double tau = t - t_init - j * (t_m + t_s);
      if (tau < t_m) {
        const double c = 2.0 * M_PI / t_m, frac = tau / t_m - std::sin(c * tau) / (2.0 * M_PI);
        R = pose[j] * Eigen::AngleAxisd(angle[j] * frac, axis[j]).toRotationMatrix();
        w = axis[j] * (angle[j] * (1.0 - std::cos(c * tau)) / t_m);
      } else {
        R = pose[j + 1];
      }
    }
    const Eigen::Vector3d f = R.transpose() * Eigen::Vector3d(0.0, 0.0, g);
    const Eigen::Vector3d ya = Ka * f + ba + 0.005 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
    const Eigen::Vector3d yg = Kg * w + bg + 0.001 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
    std::fprintf(fa, "%.6f %.9g %.9g %.9g\n", t, ya.x(), ya.y(), ya.z());
    std::fprintf(fg, "%.6f %.9g %.9g %.9g\n", t, yg.x(), yg.y(), yg.z());
  }
  std::fclose(fa);
  std::fclose(fg);
}

}  // namespace

TEST(AllanJob, RunsFromJsonRequest) {
  const fs::path d = Scratch("allan");
  WriteStaticCsv(d / "static.csv");
  const fs::path out = d / "out";
  nlohmann::json j = {{"inputs", {(d / "static.csv").string()}}, {"output", out.string()}, {"rate-hz", 100.0},
                      {"points-per-octave", 2}, {"gm-terms", 1}};
  auto req = AllanRequestFromJson(j, "job.json");
  ASSERT_TRUE(req.ok()) << req.error().ToString();
  EXPECT_EQ(req->format, "auto");
  EXPECT_EQ(req->gm_terms, 1);
  Status s = RunAllanJob(*req);
  ASSERT_TRUE(s.ok()) << s.error().ToString();
  for (const char* f : {"allan.json", "noise-priors.json", "allan_gyro_x.csv", "acf_gyro_x.csv", "allan_accel_x.csv",
                        "acf_accel_x.csv"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  const nlohmann::json a = ReadJson(out / "allan.json");
  EXPECT_EQ(a["format"], "sinsid-allan");
  ASSERT_EQ(a["channels"].size(), 2u);
  EXPECT_EQ(a["rate_hz"], 100.0);

  // Existing outputs: kept unless force.
  Status again = RunAllanJob(*req);
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error().code, ErrorCode::kIo);
  EXPECT_NE(again.error().message.find("exists"), std::string::npos);
  j["force"] = true;
  auto forced = AllanRequestFromJson(j, "job.json");
  ASSERT_TRUE(forced.ok());
  EXPECT_TRUE(RunAllanJob(*forced).ok());

  // Round trip of the request.
  auto back = AllanRequestFromJson(ToJson(*forced), "rt");
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  EXPECT_EQ(ToJson(*back), ToJson(*forced));
}

TEST(AllanJob, RequestErrorsNameTheKey) {
  auto unknown = AllanRequestFromJson({{"inputs", {"a.csv"}}, {"rate_hz", 100}}, "job.json");
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.error().field, "rate_hz");
  EXPECT_EQ(unknown.error().file, "job.json");
  EXPECT_NE(unknown.error().message.find("unknown key"), std::string::npos);
  EXPECT_EQ(unknown.error().ExitStatus(), 2);
  for (const auto& [k, v] : std::vector<std::pair<std::string, nlohmann::json>>{
           {"rate-hz", "100"}, {"inputs", "a.csv"}, {"robust", 1}, {"gm-terms", 1.5}, {"output", 3}}) {
    auto bad = AllanRequestFromJson({{k, v}}, "job.json");
    ASSERT_FALSE(bad.ok()) << k;
    EXPECT_EQ(bad.error().field, k);
    EXPECT_NE(bad.error().message.find("expected"), std::string::npos) << bad.error().ToString();
  }
  EXPECT_FALSE(AllanRequestFromJson(nlohmann::json::array(), "job.json").ok());
  // Bad values are reported by the job, as by the CLI.
  AllanRequest r;
  r.inputs = {"a.csv"};
  r.output = "unused";
  r.format = "xyz";
  Status s = RunAllanJob(r);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.error().field, "format");
  EXPECT_FALSE(RunAllanJob(AllanRequest{}).ok());  // no inputs
}

TEST(StaticCalibrationJob, RunsFromJsonRequest) {
  const fs::path d = Scratch("calibrate");
  WriteMultiPosition(d / "acc.txt", d / "gyro.txt");
  const fs::path out = d / "out";
  nlohmann::json j = {{"acc", (d / "acc.txt").string()}, {"gyro", (d / "gyro.txt").string()},
                      {"output", out.string()}, {"init-static-s", 9.0}};
  auto req = StaticCalibrationRequestFromJson(j, "job.json");
  ASSERT_TRUE(req.ok()) << req.error().ToString();
  EXPECT_EQ(req->gyro_cost, "imu_tk");
  EXPECT_EQ(req->gravity, 9.81744);
  std::vector<std::string> lines;
  auto r = RunStaticCalibrationJob(*req, [&](const std::string& l) { lines.push_back(l); });
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  EXPECT_EQ(lines.size(), r->plausibility.size());
  for (const char* f : {"calibration.json", "calibration_report.json", "static_poses.csv"}) {
    EXPECT_TRUE(fs::exists(out / f)) << f;
  }
  const nlohmann::json rep = ReadJson(out / "calibration_report.json");
  EXPECT_EQ(rep["format"], "sinsid-calibrate-static");
  EXPECT_EQ(rep["n_poses"], r->selected.size());
  EXPECT_GE(r->selected.size(), 9u);

  // Existing outputs: kept unless force.
  auto again = RunStaticCalibrationJob(*req);
  ASSERT_FALSE(again.ok());
  EXPECT_EQ(again.error().code, ErrorCode::kIo);

  // A wrong raw conversion: an error naming the flag, no output; written with allow-implausible.
  j["acc-counts-per-si"] = 3.0;
  j["output"] = (d / "bad").string();
  auto bad_req = StaticCalibrationRequestFromJson(j, "job.json");
  ASSERT_TRUE(bad_req.ok());
  auto bad = RunStaticCalibrationJob(*bad_req);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.error().field, "--acc-counts-per-si");
  EXPECT_NE(bad.error().message.find("(--allow-implausible writes the result anyway)"), std::string::npos);
  EXPECT_EQ(bad.error().ExitStatus(), 2);
  EXPECT_FALSE(fs::exists(d / "bad" / "calibration.json"));
  j["allow-implausible"] = true;
  auto allowed_req = StaticCalibrationRequestFromJson(j, "job.json");
  ASSERT_TRUE(allowed_req.ok());
  lines.clear();
  auto allowed = RunStaticCalibrationJob(*allowed_req, [&](const std::string& l) { lines.push_back(l); });
  ASSERT_TRUE(allowed.ok()) << allowed.error().ToString();
  EXPECT_TRUE(fs::exists(d / "bad" / "calibration.json"));
  bool named = false;
  for (const auto& l : lines) named |= l.starts_with("error: ") && l.ends_with("[--acc-counts-per-si]");
  EXPECT_TRUE(named);
  const nlohmann::json rep2 = ReadJson(d / "bad" / "calibration_report.json");
  bool flagged = false;
  for (const auto& f : rep2["plausibility"]) flagged |= f["flag"] == "--acc-counts-per-si";
  EXPECT_TRUE(flagged);

  auto back = StaticCalibrationRequestFromJson(ToJson(*allowed_req), "rt");
  ASSERT_TRUE(back.ok()) << back.error().ToString();
  EXPECT_EQ(ToJson(*back), ToJson(*allowed_req));
}

TEST(StaticCalibrationJob, RequestErrorsNameTheKey) {
  auto unknown = StaticCalibrationRequestFromJson({{"acc", "a"}, {"counts", 3}}, "job.json");
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.error().field, "counts");
  EXPECT_EQ(unknown.error().file, "job.json");
  EXPECT_NE(unknown.error().message.find("unknown key"), std::string::npos);
  for (const auto& [k, v] : std::vector<std::pair<std::string, nlohmann::json>>{
           {"gravity", "9.8"}, {"acc", 1}, {"allow-implausible", "yes"}, {"offset-counts", true}}) {
    auto bad = StaticCalibrationRequestFromJson({{k, v}}, "job.json");
    ASSERT_FALSE(bad.ok()) << k;
    EXPECT_EQ(bad.error().field, k);
    EXPECT_NE(bad.error().message.find("expected"), std::string::npos) << bad.error().ToString();
  }
  StaticCalibrationRequest r;
  EXPECT_FALSE(RunStaticCalibrationJob(r).ok());  // no files
  r.acc = r.gyro = "missing.txt";
  r.output = "unused";
  auto missing = RunStaticCalibrationJob(r);
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.error().file, "missing.txt");
}
