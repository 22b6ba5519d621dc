// RunIdentifyJob (solvers/identify_job.hpp): the one identification that the
// CLI, a service job and an MPI rank call. A request from JSON (the flag
// names) gives byte-identical outputs to the same request built in code; the
// request's errors name the key; existing outputs are refused before any
// replay; the preset a drive's mapping names is taken and said.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/test_paths.hpp"
#include "replay/replay_test_util.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/solvers/identify_job.hpp"

namespace sinsid::solvers {
namespace {

std::string ReadAll(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string WriteDrive(const std::filesystem::path& dir, const std::string& preset) {
  static const sim::SimulationResult sim = test::Simulate(test::ShortScenarioJson(5, 1, 100.0));
  io::Drive d = sim.drive;
  d.meta.imu_preset = preset;
  const std::string path = (dir / ("d" + preset + ".sdrv")).string();
  EXPECT_TRUE(io::WriteDriveFile(d, path, true).ok());
  return path;
}

TEST(IdentifyJob, JsonRequestGivesTheSameOutputsAsTheRequestInCode) {
  const auto dir = test::ScratchDir("identify_job");
  IdentifyRequest q;
  q.drives = {WriteDrive(dir, "")};
  q.params = "gnss.all.sigma_scale,gyro.z.scale_factor_ppm";
  q.max_evals = 12, q.max_iterations = 3, q.threads = 2;
  q.output = (dir / "a").string();
  q.force = true;
  auto a = RunIdentifyJob(q);
  ASSERT_TRUE(a.ok()) << a.error().ToString();
  ASSERT_EQ(a->result.parameters.size(), 2u);
  ASSERT_EQ(a->context.inputs.size(), 1u);
  EXPECT_EQ(a->context.inputs[0].first, q.drives[0]);
  // The same request through its JSON form (what a service job or a fleet
  // manifest carries), threads changed: results do not depend on them.
  nlohmann::json j = ToJson(q);
  j["output"] = (dir / "b").string();
  j["threads"] = 1;
  auto qb = IdentifyRequestFromJson(j, "request.json");
  ASSERT_TRUE(qb.ok()) << qb.error().ToString();
  auto b = RunIdentifyJob(*qb);
  ASSERT_TRUE(b.ok()) << b.error().ToString();
  for (const char* f : {"calibration.json", "trace.csv"}) {
    EXPECT_EQ(ReadAll(dir / "a" / f), ReadAll(dir / "b" / f)) << f;
  }
  // Existing outputs without force: refused before anything runs.
  q.force = false;
  auto c = RunIdentifyJob(q);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.error().message.find("use --force"), std::string::npos) << c.error().ToString();
}

TEST(IdentifyJob, RequestErrorsNameTheKey) {
  struct Case {
    nlohmann::json j;
    const char* key;
  };
  const Case cases[] = {
      {{{"drives", "a.sdrv"}}, "drives"},
      {{{"drives", {"a.sdrv"}}, {"max-evals", 1.5}}, "max-evals"},
      {{{"drives", {"a.sdrv"}}, {"max_evals", 10}}, "max_evals"},
      {{{"force", "yes"}}, "force"},
  };
  for (const Case& c : cases) {
    auto r = IdentifyRequestFromJson(c.j, "request.json");
    ASSERT_FALSE(r.ok()) << c.j.dump();
    EXPECT_EQ(r.error().field, c.key) << r.error().ToString();
    EXPECT_EQ(r.error().file, "request.json");
  }
  EXPECT_FALSE(IdentifyRequestFromJson(nlohmann::json::array(), "request.json").ok());
  IdentifyRequest none;
  none.output = "x";
  EXPECT_FALSE(RunIdentifyJob(none).ok());  // no drive
}

TEST(IdentifyJob, TakesThePresetTheDrivesMappingNamesAndSaysSo) {
  const auto dir = test::ScratchDir("identify_job_preset");
  IdentifyRequest q;
  q.drives = {WriteDrive(dir, "tactical")};
  q.params = "gnss.all.sigma_scale";
  q.max_evals = 4, q.max_iterations = 1;
  q.output = (dir / "a").string();
  q.force = true;
  std::vector<std::string> notes;
  IdentifyJobHooks h;
  h.note = [&](const std::string& n) { notes.push_back(n); };
  auto a = RunIdentifyJob(q, h);
  ASSERT_TRUE(a.ok()) << a.error().ToString();
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_EQ(notes[0], "preset tactical (named by the drive's import mapping)");
  EXPECT_EQ(a->result.unit_config.preset, "tactical");
  // --preset naming another one than a config file is an error (which one?).
  const auto cfg = dir / "c.json";
  std::ofstream(cfg) << R"({"preset": "mems"})";
  q.config = cfg.string();
  q.preset = "navigation";
  auto b = RunIdentifyJob(q, h);
  ASSERT_FALSE(b.ok());
  EXPECT_EQ(b.error().field, "preset");
}

}  // namespace
}  // namespace sinsid::solvers
