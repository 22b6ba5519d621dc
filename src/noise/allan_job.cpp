// One Allan analysis job, see include/sinsid/noise/allan_job.hpp.
#include "sinsid/noise/allan_job.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "sinsid/io/drive_file.hpp"
#include "sinsid/noise/allan.hpp"
#include "sinsid/noise/noise_model.hpp"
#include "sinsid/noise/static_record.hpp"

namespace sinsid::noise {
namespace {

namespace fs = std::filesystem;

/// A small text output file; an existing file only with `force` (the
/// messages of the CLI's WriteText).
Status WriteAllanFile(const fs::path& p, const std::string& text, bool force) {
  if (fs::exists(p) && !force) return IoError(p.string(), "exists (use --force to overwrite)");
  std::ofstream f(p);
  if (!f || !(f << text)) return IoError(p.string(), "cannot write");
  return {};
}

}  // namespace

Expected<AllanRequest> AllanRequestFromJson(const nlohmann::json& j, const std::string& where) {
  if (!j.is_object()) return BadInput(where, 0, "", "allan request must be a JSON object");
  AllanRequest r;
  auto bad = [&](const std::string& k, const std::string& m) { return BadInput(where, 0, k, m); };
  for (const auto& [k, v] : j.items()) {
    auto str = [&](std::string* out) -> Status {
      if (!v.is_string()) return bad(k, "expected a string");
      *out = v.get<std::string>();
      return {};
    };
    auto strs = [&](std::vector<std::string>* out) -> Status {
      if (!v.is_array() || !std::all_of(v.begin(), v.end(), [](const auto& e) { return e.is_string(); })) {
        return bad(k, "expected an array of strings");
      }
      *out = v.get<std::vector<std::string>>();
      return {};
    };
    auto num_i = [&](int* out) -> Status {
      if (!v.is_number_integer()) return bad(k, "expected an integer");
      *out = v.get<int>();
      return {};
    };
    auto num = [&](double* out) -> Status {
      if (!v.is_number()) return bad(k, "expected a number");
      *out = v.get<double>();
      return {};
    };
    auto flag = [&](bool* out) -> Status {
      if (!v.is_boolean()) return bad(k, "expected true or false");
      *out = v.get<bool>();
      return {};
    };
    Status s;
    if (k == "inputs") s = strs(&r.inputs);
    else if (k == "output") s = str(&r.output);
    else if (k == "format") s = str(&r.format);
    else if (k == "rate-hz") s = num(&r.rate_hz);
    else if (k == "gyro-unit") s = str(&r.gyro_unit);
    else if (k == "accel-unit") s = str(&r.accel_unit);
    else if (k == "quantity") s = str(&r.quantity);
    else if (k == "axis") s = str(&r.axis);
    else if (k == "points-per-octave") s = num_i(&r.points_per_octave);
    else if (k == "gm-terms") s = num_i(&r.gm_terms);
    else if (k == "robust") s = flag(&r.robust);
    else if (k == "outlier-k") s = num(&r.outlier_k);
    else if (k == "force") s = flag(&r.force);
    else return bad(k, "unknown key (the names of sinsid allan's flags without --)");
    if (!s) return s.error();
  }
  return r;
}

nlohmann::json ToJson(const AllanRequest& r) {
  return {{"inputs", r.inputs},
          {"output", r.output},
          {"format", r.format},
          {"rate-hz", r.rate_hz},
          {"gyro-unit", r.gyro_unit},
          {"accel-unit", r.accel_unit},
          {"quantity", r.quantity},
          {"axis", r.axis},
          {"points-per-octave", r.points_per_octave},
          {"gm-terms", r.gm_terms},
          {"robust", r.robust},
          {"outlier-k", r.outlier_k},
          {"force", r.force}};
}

Status RunAllanJob(const AllanRequest& a) {
  if (a.inputs.empty()) return Error{ErrorCode::kBadUsage, "allan", 0, "inputs", "at least one input is required"};
  if (a.output.empty()) return Error{ErrorCode::kBadUsage, "allan", 0, "--out", "output folder is required"};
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
    if (!d) return d.error();
    rec = StaticRecordFromDrive(*d, in0, {});
  } else if (fmt == "f64") {
    auto u = UnitToSi(a.quantity == "gyro" ? a.gyro_unit : a.accel_unit);
    if (!u) return u.error();
    rec = ReadRawF64(in0, a.rate_hz, a.quantity == "gyro" ? SensorKind::kGyro : SensorKind::kAccel, a.axis, *u);
  } else if (fmt == "csv") {
    auto ug = UnitToSi(a.gyro_unit), ua = UnitToSi(a.accel_unit);
    if (!ug) return ug.error();
    if (!ua) return ua.error();
    rec = ReadCsvRecord(a.inputs, a.rate_hz, *ug, *ua);
  }
  if (!rec) return rec.error();
  std::error_code ec;
  fs::create_directories(a.output, ec);
  if (ec) return IoError(a.output, "cannot create the output folder: " + ec.message());
  nlohmann::json out = {{"format", "sinsid-allan"}, {"version", 1}, {"inputs", a.inputs}, {"rate_hz", rec->rate_hz},
                        {"notes", rec->notes}, {"units", {{"gyro_input", a.gyro_unit}, {"accel_input", a.accel_unit}}},
                        {"channels", nlohmann::json::array()}};
  std::vector<Prior> priors;
  for (StaticChannel& ch : rec->channels) {
    OutlierReport orep;
    if (a.robust) orep = ReplaceOutliersMad(&ch.y, a.outlier_k);
    auto c = ComputeAllanDeviation(ch.y.data(), ch.y.size(), rec->rate_hz, {.points_per_octave = a.points_per_octave});
    if (!c) return c.error();
    AllanFitOptions io = AllanFitOptions::Ieee(), go = AllanFitOptions::GaussMarkov(a.gm_terms);
    io.huber = go.huber = a.robust;
    auto ieee = FitAllan(*c, io);
    auto gm = FitAllan(*c, go);
    if (!ieee) return ieee.error();
    if (!gm) return gm.error();
    UpdateConfidenceIntervals(ieee->model_slope, &*c);  // bands from the descriptive model
    auto acf = ComputeAutocovariance(ch.y.data(), ch.y.size(), rec->rate_hz, ch.y.size() / 20);
    nlohmann::json acf_j;
    std::string acf_csv = "lag_s,autocovariance,model\n";
    if (acf) {
      auto af = FitAutocovariance(*acf, {.n_gauss_markov = a.gm_terms, .huber = a.robust}, &gm->model);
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
    if (Status st = WriteAllanFile(fs::path(a.output) / ("allan_" + ch.name + ".csv"), csv, a.force); !st) return st;
    if (Status st = WriteAllanFile(fs::path(a.output) / ("acf_" + ch.name + ".csv"), acf_csv, a.force); !st) return st;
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
  if (Status st = WriteAllanFile(fs::path(a.output) / "allan.json", out.dump(1), a.force); !st) return st;
  return WriteAllanFile(fs::path(a.output) / "noise-priors.json", PriorsToJson(priors).dump(1), a.force);
}

}  // namespace sinsid::noise
