// sinsid allan INPUT... -o DIR: Allan deviation, IEEE / Gauss-Markov fits,
// autocovariance GM fit, priors for `sinsid identify` (docs/noise.md).
#include <filesystem>
#include <fstream>

#include "commands.hpp"
#include "report_cli.hpp"
#include "sinsid/io/drive_file.hpp"
#include "sinsid/noise/allan.hpp"
#include "sinsid/noise/noise_model.hpp"
#include "sinsid/noise/static_record.hpp"

namespace sinsid::cli {
namespace {

struct AllanArgs {
  std::vector<std::string> inputs;
  std::string out_dir, format = "auto", gyro_unit = "rad_per_s", accel_unit = "m_per_s2", quantity = "gyro", axis = "x";
  double rate_hz = 0.0, outlier_k = 10.0;
  int points_per_octave = 4, n_gm = 2;
  bool robust = false, force = false, report = false;
};

int Run(const AllanArgs& a) {
  namespace fs = std::filesystem;
  using namespace noise;
  if (a.report) {
    if (Status s = CheckRunReportWritable(a.out_dir, a.force); !s) return Fail(s.error());
  }
  std::string fmt = a.format;
  const std::string& in0 = a.inputs[0];
  if (fmt == "auto") {
    if (in0.ends_with(".sdrv")) fmt = "sdrv";
    else if (in0.ends_with(".bin")) fmt = "f64";
    else fmt = "csv";
  }
  Expected<StaticRecord> rec = Error{ErrorCode::kBadUsage, in0, 0, "format", "unknown --format '" + fmt + "' (sdrv, f64, csv)"};
  if (fmt == "sdrv") {
    auto d = io::ReadDriveFile(in0);
    if (!d) return Fail(d.error());
    rec = StaticRecordFromDrive(*d, in0, {});
  } else if (fmt == "f64") {
    auto u = UnitToSi(a.quantity == "gyro" ? a.gyro_unit : a.accel_unit);
    if (!u) return Fail(u.error());
    rec = ReadRawF64(in0, a.rate_hz, a.quantity == "gyro" ? SensorKind::kGyro : SensorKind::kAccel, a.axis, *u);
  } else if (fmt == "csv") {
    auto ug = UnitToSi(a.gyro_unit), ua = UnitToSi(a.accel_unit);
    if (!ug) return Fail(ug.error());
    if (!ua) return Fail(ua.error());
    rec = ReadCsvRecord(a.inputs, a.rate_hz, *ug, *ua);
  }
  if (!rec) return Fail(rec.error());
  fs::create_directories(a.out_dir);
  nlohmann::json out = {{"format", "sinsid-allan"}, {"version", 1}, {"inputs", a.inputs}, {"rate_hz", rec->rate_hz},
                        {"notes", rec->notes}, {"units", {{"gyro_input", a.gyro_unit}, {"accel_input", a.accel_unit}}},
                        {"channels", nlohmann::json::array()}};
  std::vector<Prior> priors;
  for (StaticChannel& ch : rec->channels) {
    OutlierReport orep;
    if (a.robust) orep = ReplaceOutliersMad(&ch.y, a.outlier_k);
    auto c = ComputeAllanDeviation(ch.y.data(), ch.y.size(), rec->rate_hz, {.points_per_octave = a.points_per_octave});
    if (!c) return Fail(c.error());
    AllanFitOptions io = AllanFitOptions::Ieee(), go = AllanFitOptions::GaussMarkov(a.n_gm);
    io.huber = go.huber = a.robust;
    auto ieee = FitAllan(*c, io);
    auto gm = FitAllan(*c, go);
    if (!ieee) return Fail(ieee.error());
    if (!gm) return Fail(gm.error());
    UpdateConfidenceIntervals(ieee->model_slope, &*c);  // bands from the descriptive model
    auto acf = ComputeAutocovariance(ch.y.data(), ch.y.size(), rec->rate_hz, ch.y.size() / 20);
    nlohmann::json acf_j;
    std::string acf_csv = "lag_s,autocovariance,model\n";
    if (acf) {
      auto af = FitAutocovariance(*acf, {.n_gauss_markov = a.n_gm, .huber = a.robust}, &gm->model);
      if (af) {
        // Sigmas: Bartlett sandwich (docs/noise.md sec. 2); null where unavailable, see notes.
        acf_j = {{"terms", NoiseModelToJson(af->model, ch.kind, rec->rate_hz)}, {"offset", af->offset},
                 {"offset_sigma", af->offset_sd}, {"chi2_per_dof", af->summary.chi2_per_dof},
                 {"sigma_method", "bartlett_sandwich"}, {"notes", af->notes}};
        for (size_t k = 0; k < acf->lag.size(); ++k)
          acf_csv += std::to_string(acf->lag_s[k]) + "," + std::to_string(acf->value[k]) + "," +
                     std::to_string(af->model_value[k]) + "\n";
      }
    }
    std::string csv = "tau_s,adev,adev_lo,adev_hi,edf,n_terms,model_ieee,model_gm\n";
    nlohmann::json pts = nlohmann::json::array();
    for (size_t i = 0; i < c->points.size(); ++i) {
      const AllanPoint& p = c->points[i];
      char line[320];
      std::snprintf(line, sizeof line, "%.9g,%.9g,%.9g,%.9g,%.6g,%zu,%.9g,%.9g\n", p.tau_s, p.adev, p.adev_lo, p.adev_hi,
                    p.edf, p.n_terms, std::sqrt(ieee->model_avar[i]), std::sqrt(gm->model_avar[i]));
      csv += line;
      pts.push_back({{"tau_s", p.tau_s}, {"adev", p.adev}, {"adev_lo", p.adev_lo}, {"adev_hi", p.adev_hi}, {"edf", p.edf},
                     {"edf_noise", ToString(p.edf_noise)}});
    }
    if (auto st = WriteText(fs::path(a.out_dir) / ("allan_" + ch.name + ".csv"), csv, a.force); !st) return Fail(st.error());
    if (auto st = WriteText(fs::path(a.out_dir) / ("acf_" + ch.name + ".csv"), acf_csv, a.force); !st) return Fail(st.error());
    out["channels"].push_back(
        {{"name", ch.name}, {"sensor", ToString(ch.kind)}, {"axis", ch.axis}, {"n_samples", ch.y.size()},
         {"unit", ch.kind == SensorKind::kGyro ? "rad/s" : "m/s^2"}, {"confidence", c->confidence},
         {"robust", {{"enabled", a.robust}, {"replaced", orep.n_replaced}, {"threshold", orep.threshold}}},
         {"points", pts},
         {"ieee_fit", {{"terms", NoiseModelToJson(ieee->model, ch.kind, rec->rate_hz)}, {"chi2_per_dof", ieee->summary.chi2_per_dof}}},
         {"gm_fit", {{"terms", NoiseModelToJson(gm->model, ch.kind, rec->rate_hz)}, {"chi2_per_dof", gm->summary.chi2_per_dof}}},
         {"acf_gm_fit", acf_j}});
    for (auto& p : MakePriors(ch.kind, ch.axis, gm->model, &ieee->model)) priors.push_back(p);
  }
  if (auto st = WriteText(fs::path(a.out_dir) / "allan.json", out.dump(1), a.force); !st) return Fail(st.error());
  if (auto st = WriteText(fs::path(a.out_dir) / "noise-priors.json", PriorsToJson(priors).dump(1), a.force); !st)
    return Fail(st.error());
  if (a.report) {
    report::ReportOptions opt = BaseReportOptions();
    opt.overwrite = true;  // checked above: absent, or --force
    if (Status s = WriteRunReport(a.out_dir, RunReportPath(a.out_dir), opt); !s) return Fail(s.error());
  }
  return 0;
}

}  // namespace

void Register_allan(CLI::App& app, CommandRegistry& reg) {
  auto a = std::make_shared<AllanArgs>();
  auto* c = app.add_subcommand("allan", "Allan deviation, noise-model fits and identification priors of a static record");
  c->add_option("inputs", a->inputs, "static record(s): .sdrv drive, raw float64 .bin, or (gzip) CSV files")->required();
  c->add_option("-o,--out", a->out_dir, "output folder")->required();
  c->add_option("--format", a->format, "auto|sdrv|f64|csv");
  c->add_option("--rate-hz", a->rate_hz, "sample rate of f64/CSV records");
  c->add_option("--gyro-unit", a->gyro_unit, "rad_per_s|deg_per_s|deg_per_h");
  c->add_option("--accel-unit", a->accel_unit, "m_per_s2|g|mg|ug");
  c->add_option("--quantity", a->quantity, "f64 records: gyro|accel");
  c->add_option("--axis", a->axis, "f64 records: x|y|z");
  c->add_option("--points-per-octave", a->points_per_octave, "cluster-time spacing (1 = octave)");
  c->add_option("--gm-terms", a->n_gm, "number of Gauss-Markov terms (1..4)");
  c->add_flag("--robust", a->robust, "MAD outlier screen + Huber loss");
  c->add_option("--outlier-k", a->outlier_k, "robust: replace samples beyond k * 1.4826 MAD");
  c->add_flag("--force", a->force, "overwrite existing outputs");
  c->add_flag("--report", a->report, "also write DIR/report.html (as `sinsid report DIR`)");
  c->callback([a, &reg] { reg.action = [a] { return Run(*a); }; });
}

}  // namespace sinsid::cli
