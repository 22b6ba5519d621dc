// Readers and figure builders of the HTML report for identification and Allan
// folders (src/report/identify_figures.cpp, allan_figures.cpp): figure specs
// from known inputs, the fitted-term ADEV lines against the noise library, and
// bad input named by file and field.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "report/report_internal.hpp"
#include "sinsid/noise/noise_model.hpp"
#include "sinsid/report/report.hpp"

namespace sinsid::report {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using internal::ColumnStore;

fs::path Scratch(const std::string& name) {
  const fs::path p = fs::path(SINSID_BINARY_DIR) / "test_scratch" / "report_unit" / name;
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}
void Write(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

json Metrics(const std::string& drive, double ds_rms, std::vector<std::array<double, 4>> outages) {
  json o = json::array();
  for (const auto& w : outages) o.push_back({{"start_s", w[0]}, {"length_s", w[1]}, {"ds_end_m", w[2]}, {"ds_max_m", w[3]}});
  return {{"drive", drive}, {"innovation_objective", -100.0}, {"rms_position_innovation_m", 2.0},
          {"rms_velocity_innovation_mps", 0.1}, {"outage_ds_rms_m", ds_rms}, {"outage_ds_max_m", 2 * ds_rms},
          {"outage_velocity_rms_mps", 0.05}, {"normalized_innovation_rms", 1.0}, {"whiteness_lag1", 0.01},
          {"truth_outage_ds_rms_m", -1.0}, {"updates_rejected", 0}, {"outages", o}};
}

// A minimal identify folder: two parameters (one log, one linear), one stage.
json Qa() {
  json p0 = {{"name", "gyro.all.drift_tau_s"}, {"unit", "s"}, {"value", 900.0}, {"estimate", 900.0}, {"sigma", 100.0},
             {"factory", 720.0}, {"delta", 180.0}, {"updated", true}};
  json p1 = {{"name", "gyro.z.scale_factor_ppm"}, {"unit", "ppm"}, {"value", 0.0}, {"estimate", 150.0}, {"sigma", nullptr},
             {"factory", 0.0}, {"delta", 0.0}, {"updated", false}, {"reason", "not observable on these drives"}};
  json stage = {{"stage", "all"}, {"objective", "innovation_likelihood"}, {"parameters", {"gyro.all.drift_tau_s", "gyro.z.scale_factor_ppm"}},
                {"solver", "nlopt"}, {"algorithm", "LN_BOBYQA"}, {"options", json::object()}, {"termination", "ftol_reached"},
                {"converged", true}, {"interrupted", false}, {"iterations", 3}, {"evaluations", 4},
                {"initial_objective", 10.0}, {"final_objective", 8.0}, {"trace", json::array()}};
  return {{"schema_version", 1},
          {"tool", {{"name", "sinsid"}, {"version", "0.1.0"}, {"git_hash", "abc123"}}},
          {"inputs", {{{"path", "d.sdrv"}, {"sha256", std::string(64, 'a')}}}},
          {"config_sha256", std::string(64, 'b')},
          {"solver", {{"workflow", "nlopt:LN_BOBYQA"}, {"rounds", 1}, {"interrupted", false}, {"evaluations", 9}, {"stages", {stage}}}},
          {"parameters", {p0, p1}},
          {"correlation", {{"names", {"gyro.all.drift_tau_s", "gyro.z.scale_factor_ppm"}}, {"matrix", {{1.0, 0.5}, {0.5, 1.0}}}}},
          {"posterior", {{"information", "x"}, {"rank", 1}, {"parameters", 2}, {"condition_number", 1e9}}},
          {"metrics", {{"before", {Metrics("d.sdrv", 3.0, {{{75, 15, 2.0, 4.0}}, {{100, 20, 3.0, 5.0}}})}},
                       {"after", {Metrics("d.sdrv", 2.0, {{{75, 15, 1.5, 3.0}}, {{100, 20, 2.5, 4.5}}})}},
                       {"scoring_outages", json::object()}}},
          {"run", {{"started_utc", "2026-01-01T00:00:00Z"}, {"wall_s", 1.5}, {"replay_s", 1.0}, {"stage_wall_s", {1.0}},
                   {"evaluations_per_s", 6.0}}}};
}
const char* kTrace =
    "stage,iteration,evaluations,objective,best,u:all:gyro.all.drift_tau_s,u:all:gyro.z.scale_factor_ppm\n"
    "all,1,1,10,10,6.579251212,0\n"
    "all,2,2,9,9,6.7,0.5\n"
    "all,3,4,8,8,6.802394763,1.5\n";

fs::path IdentifyFolder(const std::string& name, const json& qa = Qa()) {
  const fs::path d = Scratch(name);
  Write(d / "qa.json", qa.dump(1));
  Write(d / "calibration.json", json{{"identification", {{"parameters", json::array()}}}}.dump());
  Write(d / "trace.csv", kTrace);
  return d;
}

std::map<std::string, internal::FigureResult> BuildAll(const internal::IdentifyRun& r, ColumnStore& cs) {
  std::map<std::string, internal::FigureResult> out;
  for (const auto& def : internal::IdentifyFigures(r)) {
    auto f = def.build(r, cs);
    EXPECT_TRUE(f) << def.id << ": " << (f ? "" : f.error().ToString());
    if (f) out[def.id] = *f;
  }
  return out;
}

TEST(ReportIdentify, FiguresFromAKnownFolder) {
  const fs::path d = IdentifyFolder("ident_ok");
  auto r = internal::ReadIdentifyRun(d.string());
  ASSERT_TRUE(r) << r.error().ToString();
  // The transform is the caller's: record what it is asked.
  std::vector<std::pair<std::string, double>> asked;
  r->to_value = [&](const std::string& name, double u, double* v) {
    asked.emplace_back(name, u);
    if (name == "gyro.all.drift_tau_s") *v = std::exp(u);
    else if (name == "gyro.z.scale_factor_ppm") *v = 100.0 * u;
    else return false;
    return true;
  };
  ColumnStore cs;
  auto f = BuildAll(*r, cs);
  for (const char* id : {"parameters", "held", "correlation", "outage_ds_1", "metrics_table", "objective_1", "trajectory_1_1",
                         "trajectory_1_2"}) {
    ASSERT_TRUE(f.contains(id)) << id;
    ASSERT_TRUE(f[id].spec) << id << ": " << f[id].omitted_reason;
  }
  // Trajectory: the three u of each column, in the parameter's unit (axis label, factory line).
  ASSERT_EQ(asked.size(), 6u);
  EXPECT_EQ(asked[0].first, "gyro.all.drift_tau_s");
  EXPECT_DOUBLE_EQ(asked[2].second, 6.802394763);
  EXPECT_EQ(asked[5].first, "gyro.z.scale_factor_ppm");
  const json& t1 = *f["trajectory_1_1"].spec;
  EXPECT_EQ(t1["ylabel"], "gyro.all.drift_tau_s (s)");
  EXPECT_EQ(t1["hlines"][0]["y"], 720.0);                 // factory
  EXPECT_EQ(t1["hlines"][1]["y"], 900.0);                 // field value (updated)
  EXPECT_EQ((*f["trajectory_1_2"].spec)["hlines"].size(), 1u);  // held: no field line
  EXPECT_EQ(cs.Size(t1["series"][0]["y"].get<std::string>()), 3u);
  // Objective: objective and best over 3 iterations.
  const json& ob = *f["objective_1"].spec;
  EXPECT_EQ(ob["series"].size(), 2u);
  EXPECT_EQ(cs.Size(ob["series"][0]["y"].get<std::string>()), 3u);
  // dS per outage: 4 bar series over 2 outages.
  const json& ds = *f["outage_ds_1"].spec;
  EXPECT_EQ(ds["type"], "bars");
  EXPECT_EQ(ds["series"].size(), 4u);
  EXPECT_EQ(cs.Size(ds["series"][0]["y"].get<std::string>()), 2u);
  EXPECT_NE(ds["note"].get<std::string>().find("3.00 m -> 2.00 m"), std::string::npos) << ds["note"];
  // Held table: the held one with its reason, not the updated one.
  const json& held = *f["held"].spec;
  ASSERT_EQ(held["rows"].size(), 1u);
  EXPECT_EQ(held["rows"][0][0], "gyro.z.scale_factor_ppm");
  EXPECT_EQ(held["rows"][0][5], "not observable on these drives");
  EXPECT_EQ(held["rows"][0][3], "undetermined");  // sigma null
  // Heat map carries the matrix; parameters carry factory/estimate/sigma.
  EXPECT_EQ((*f["correlation"].spec)["matrix"][0][1], 0.5);
  EXPECT_EQ((*f["parameters"].spec)["rows"][0]["factory"], 720.0);
  EXPECT_TRUE((*f["parameters"].spec)["rows"][1]["sigma"].is_null());
  // Summary table: solver, termination, evaluations, wall time, version + git hash, input hash.
  const std::string table = internal::IdentifySummaryTable(*r, "test").dump();
  for (const std::string& s : std::vector<std::string>{"LN_BOBYQA", "ftol_reached", "9 replays", "1.5 s wall", "git abc123",
                                                        std::string(64, 'a')}) {
    EXPECT_NE(table.find(s), std::string::npos) << s;
  }
}

TEST(ReportIdentify, WithoutTransformTheSolverCoordinateIsShown) {
  auto r = internal::ReadIdentifyRun(IdentifyFolder("ident_u").string());
  ASSERT_TRUE(r);
  ColumnStore cs;
  auto f = BuildAll(*r, cs);
  ASSERT_TRUE(f["trajectory_1_1"].spec);
  EXPECT_EQ((*f["trajectory_1_1"].spec)["ylabel"], "solver coordinate u");
  EXPECT_FALSE((*f["trajectory_1_1"].spec).contains("hlines"));  // factory is not in solver units
}

TEST(ReportIdentify, OlderQaWithoutPerOutageMetricsIsNamedNotDrawn) {
  json qa = Qa();
  qa["metrics"]["before"][0].erase("outages");
  qa["metrics"]["after"][0].erase("outages");
  auto r = internal::ReadIdentifyRun(IdentifyFolder("ident_old", qa).string());
  ASSERT_TRUE(r) << r.error().ToString();
  ColumnStore cs;
  auto f = BuildAll(*r, cs);
  EXPECT_FALSE(f["outage_ds_1"].spec);
  EXPECT_NE(f["outage_ds_1"].omitted_reason.find("per-outage"), std::string::npos);
}

std::string ErrorOf(const fs::path& d) {
  auto r = internal::ReadIdentifyRun(d.string());
  return r ? std::string("(no error)") : r.error().ToString();
}

TEST(ReportIdentify, BadInputIsNamed) {
  {  // missing files: all named at once
    const fs::path d = IdentifyFolder("ident_missing");
    fs::remove(d / "trace.csv");
    fs::remove(d / "calibration.json");
    const std::string e = ErrorOf(d);
    EXPECT_NE(e.find("calibration.json, trace.csv"), std::string::npos) << e;
  }
  {  // malformed field: file and JSON path
    json qa = Qa();
    qa["parameters"][1]["sigma"] = "large";
    const std::string e = ErrorOf(IdentifyFolder("ident_sigma", qa));
    EXPECT_NE(e.find("qa.json"), std::string::npos) << e;
    EXPECT_NE(e.find("field 'parameters[1].sigma': expected a number or null"), std::string::npos) << e;
  }
  {
    json qa = Qa();
    qa["metrics"]["after"][0]["outages"][1].erase("ds_end_m");
    const std::string e = ErrorOf(IdentifyFolder("ident_outage", qa));
    EXPECT_NE(e.find("metrics.after[0].outages[1].ds_end_m': missing"), std::string::npos) << e;
  }
  {
    json qa = Qa();
    qa["correlation"]["matrix"][1] = {1.0};
    const std::string e = ErrorOf(IdentifyFolder("ident_corr", qa));
    EXPECT_NE(e.find("correlation.matrix[1]"), std::string::npos) << e;
  }
  {
    json qa = Qa();
    qa["parameters"][1].erase("reason");  // held without a reason
    const std::string e = ErrorOf(IdentifyFolder("ident_reason", qa));
    EXPECT_NE(e.find("parameters[1].reason': missing"), std::string::npos) << e;
  }
  {  // not JSON at all
    const fs::path d = IdentifyFolder("ident_json");
    Write(d / "qa.json", "{\"schema_version\": 1,");
    const std::string e = ErrorOf(d);
    EXPECT_NE(e.find("qa.json"), std::string::npos);
    EXPECT_NE(e.find("not valid JSON"), std::string::npos) << e;
  }
  {  // trace stage not in qa.json: file, line, field
    const fs::path d = IdentifyFolder("ident_stage");
    Write(d / "trace.csv", std::string(kTrace) + "deterministic,1,1,5,5,6.6,0\n");
    const std::string e = ErrorOf(d);
    EXPECT_NE(e.find("trace.csv:5: field 'stage'"), std::string::npos) << e;
  }
  {  // a trace column missing from the header
    const fs::path d = IdentifyFolder("ident_col");
    Write(d / "trace.csv", "stage,iteration,objective,best\nall,1,2,3\n");
    const std::string e = ErrorOf(d);
    EXPECT_NE(e.find("trace.csv:1: field 'evaluations'"), std::string::npos) << e;
  }
}

// ---- Allan ---------------------------------------------------------------------
noise::NoiseModel Model() {
  noise::NoiseModel m;
  using noise::TermKind;
  m.terms.push_back({TermKind::kQuantization, 2e-6, 1e-7, 0, 0, false});
  m.terms.push_back({TermKind::kWhite, 3e-4, 1e-6, 0, 0, false});
  m.terms.push_back({TermKind::kBiasInstability, 5e-6, 1e-7, 0, 0, false});
  m.terms.push_back({TermKind::kRateRandomWalk, 2e-7, 1e-8, 0, 0, false});
  m.terms.push_back({TermKind::kRateRamp, 1e-9, 1e-10, 0, 0, true});
  m.terms.push_back({TermKind::kGaussMarkov, 4e-5, 1e-6, 30.0, 2.0, false});
  return m;
}

TEST(ReportAllan, TermLinesMatchTheNoiseLibrary) {
  const double rate = 200.0, tau0 = 1.0 / rate;
  for (auto kind : {noise::SensorKind::kGyro, noise::SensorKind::kAccel}) {
    const noise::NoiseModel m = Model();
    const json terms = noise::NoiseModelToJson(m, kind, rate);
    ASSERT_EQ(terms.size(), m.terms.size());
    for (size_t t = 0; t < m.terms.size(); ++t) {
      for (double mm : {1.0, 2.0, 17.0, 1000.0, 123456.0}) {
        const double want = std::sqrt(noise::NoiseModel::TermAvar(m.terms[t], mm, tau0));
        EXPECT_NEAR(internal::TermAdev(terms[t], mm, tau0), want, 1e-12 * want) << terms[t]["kind"] << " m " << mm;
      }
    }
  }
  EXPECT_TRUE(std::isnan(internal::TermAdev(json{{"kind", "flicker"}}, 1, 1)));
}

// allan.json + allan_<ch>.csv as `sinsid allan` writes them (model columns from the library).
fs::path AllanFolder(const std::string& name) {
  const fs::path d = Scratch(name);
  const double rate = 100.0;
  const noise::NoiseModel m = Model();
  json ch = {{"name", "gyro_x"}, {"sensor", "gyro"}, {"axis", "x"}, {"n_samples", 100000}, {"unit", "rad/s"},
             {"confidence", 0.683}, {"points", json::array()},
             {"ieee_fit", {{"terms", noise::NoiseModelToJson(m, noise::SensorKind::kGyro, rate)}, {"chi2_per_dof", 1.1}}},
             {"gm_fit", {{"terms", noise::NoiseModelToJson(m, noise::SensorKind::kGyro, rate)}, {"chi2_per_dof", 1.2}}}};
  Write(d / "allan.json", json{{"format", "sinsid-allan"}, {"version", 1}, {"inputs", {"s.csv"}}, {"rate_hz", rate},
                               {"channels", {ch}}}.dump(1));
  std::string csv = "tau_s,adev,adev_lo,adev_hi,edf,n_terms,model_ieee,model_gm\n";
  for (int k = 0; k < 12; ++k) {
    const double mm = std::pow(2.0, k), a = std::sqrt(m.Avar(mm, 1.0 / rate));
    csv += std::to_string(mm / rate) + "," + std::to_string(a) + "," + std::to_string(0.9 * a) + "," + std::to_string(1.1 * a) +
           ",10,1," + std::to_string(a) + "," + std::to_string(a) + "\n";
  }
  Write(d / "allan_gyro_x.csv", csv);
  return d;
}

TEST(ReportAllan, FiguresFromAKnownFolder) {
  auto r = internal::ReadAllanRun(AllanFolder("allan_ok").string());
  ASSERT_TRUE(r) << r.error().ToString();
  ColumnStore cs;
  std::set<std::string> ids;
  for (const auto& def : internal::AllanFigures(*r)) {
    auto f = def.build(*r, cs);
    ASSERT_TRUE(f) << f.error().ToString();
    ASSERT_TRUE(f->spec) << def.id << ": " << f->omitted_reason;
    ids.insert(def.id);
    if (def.id != "adev_gyro_x_ieee") continue;
    const json& s = *f->spec;
    EXPECT_TRUE(s["xlog"].get<bool>());
    EXPECT_TRUE(s["ylog"].get<bool>());
    EXPECT_EQ(s["ylabel"], "Allan deviation (deg/h)");
    // ADEV, its band, the model sum, then one line per fitted term.
    ASSERT_EQ(s["series"].size(), 4u + Model().terms.size());
    EXPECT_EQ(s["bands"][0]["hi"], 1);
    EXPECT_EQ(s["bands"][0]["lo"], 2);
    EXPECT_NE(s["series"][5]["label"].get<std::string>().find("ARW N = "), std::string::npos) << s["series"][5]["label"];
    EXPECT_NE(s["series"][8]["label"].get<std::string>().find("(at bound)"), std::string::npos);
    EXPECT_NE(s["series"][9]["label"].get<std::string>().find("tau = 30 +- 2 s"), std::string::npos) << s["series"][9]["label"];
    EXPECT_EQ(cs.Size(s["series"][0]["y"].get<std::string>()), 12u);
  }
  EXPECT_EQ(ids, (std::set<std::string>{"adev_gyro_x_ieee", "adev_gyro_x_gm", "terms"}));
}

TEST(ReportAllan, BadInputIsNamed) {
  auto err = [](const fs::path& d) {
    auto r = internal::ReadAllanRun(d.string());
    return r ? std::string("(no error)") : r.error().ToString();
  };
  {
    const fs::path d = AllanFolder("allan_nocsv");
    fs::remove(d / "allan_gyro_x.csv");
    EXPECT_NE(err(d).find("missing allan_gyro_x.csv"), std::string::npos) << err(d);
  }
  auto edit = [&](const std::string& name, auto f) {
    const fs::path d = AllanFolder(name);
    std::ifstream in(d / "allan.json");
    json j = json::parse(in);
    f(j);
    Write(d / "allan.json", j.dump());
    return err(d);
  };
  std::string e = edit("allan_unit", [](json& j) { j["channels"][0]["unit"] = "deg/s"; });
  EXPECT_NE(e.find("field 'channels[0].unit'"), std::string::npos) << e;
  e = edit("allan_kind", [](json& j) { j["channels"][0]["gm_fit"]["terms"][1]["kind"] = "flicker"; });
  EXPECT_NE(e.find("channels[0].gm_fit.terms[1].kind': unknown noise term 'flicker'"), std::string::npos) << e;
  e = edit("allan_value", [](json& j) { j["channels"][0]["ieee_fit"]["terms"][5]["tau_s"]["value"] = "x"; });
  EXPECT_NE(e.find("channels[0].ieee_fit.terms[5].tau_s.value': expected a number"), std::string::npos) << e;
  e = edit("allan_format", [](json& j) { j["format"] = "other"; });
  EXPECT_NE(e.find("field 'format'"), std::string::npos) << e;
  {
    const fs::path d = AllanFolder("allan_tau");
    Write(d / "allan_gyro_x.csv", "tau_s,adev,adev_lo,adev_hi,model_ieee,model_gm\n0.1,1,1,1,1,1\n0.05,1,1,1,1,1\n");
    EXPECT_NE(err(d).find("allan_gyro_x.csv:3: field 'tau_s'"), std::string::npos) << err(d);
  }
}

TEST(Report, FolderKindIsRecognizedOrNamed) {
  const fs::path d = Scratch("not_a_run");
  Write(d / "x.txt", "");
  ReportOptions opt;
  Status s = WriteReport(d.string(), (d / "r.html").string(), opt);
  ASSERT_FALSE(s);
  const std::string e = s.error().ToString();
  for (const char* f : {"summary.json", "qa.json", "allan.json"}) EXPECT_NE(e.find(f), std::string::npos) << e;
  // An identify folder with a missing file: named (before the web folder is looked up).
  const fs::path i = IdentifyFolder("ident_report");
  fs::remove(i / "qa.json");
  opt.web_dir = (d / "no-web").string();
  s = WriteReport(i.string(), (i / "r.html").string(), opt);
  ASSERT_FALSE(s);
  EXPECT_NE(s.error().ToString().find("missing qa.json"), std::string::npos) << s.error().ToString();
}

}  // namespace
}  // namespace sinsid::report
