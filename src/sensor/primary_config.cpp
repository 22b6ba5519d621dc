// PrimaryProcessingConfig: validation, JSON parse and echo (edge units in keys).
#include <cmath>
#include <optional>
#include <utility>

#include "sinsid/sensor/primary_processing.hpp"

namespace sinsid::sensor {
namespace {

using nlohmann::json;

template <class E>
struct EnumName {
  E value;
  const char* name;
};

constexpr EnumName<Counteraction> kCounteractions[] = {
    {Counteraction::kReplaceByPrediction, "replace_by_prediction"},
    {Counteraction::kHoldLastGood, "hold_last_good"},
    {Counteraction::kFlagOnly, "flag_only"}};
constexpr EnumName<PredictorModel> kPredictorModels[] = {{PredictorModel::kLocalLevel, "local_level"},
                                                         {PredictorModel::kLocalTrend, "local_trend"}};
constexpr EnumName<SmootherStructure> kSmootherStructures[] = {
    {SmootherStructure::kExponential, "exponential"}, {SmootherStructure::kKalman, "kalman"}};
constexpr EnumName<RateIntegration> kRateIntegrations[] = {{RateIntegration::kTrapezoid, "trapezoid"},
                                                           {RateIntegration::kRectangular, "rectangular"}};
constexpr EnumName<ConingSculling> kConingSculling[] = {
    {ConingSculling::kNone, "none"},
    {ConingSculling::kMultiSample, "multi_sample"},
    {ConingSculling::kMultiSamplePrevious, "multi_sample_previous"}};

template <class E, size_t N>
const char* NameOf(const EnumName<E> (&table)[N], E v) {
  for (const auto& e : table)
    if (e.value == v) return e.name;
  return "?";
}

/// Reads the keys of one JSON section; every read marks the key as known so
/// that Finish() can reject unknown keys by name.
class Section {
 public:
  Section(const json& j, std::string path, const std::string& where)
      : j_(j), path_(std::move(path)), where_(where) {}

  [[nodiscard]] std::optional<Error> Check() const {
    if (!j_.is_object()) return BadInput(where_, 0, path_.empty() ? "(root)" : path_, "expected an object");
    return std::nullopt;
  }
  std::string Key(const std::string& k) const { return path_.empty() ? k : path_ + "." + k; }

  void Bool(const char* k, bool* out) {
    known_.push_back(k);
    if (err_ || !j_.contains(k)) return;
    if (!j_[k].is_boolean()) { err_ = BadInput(where_, 0, Key(k), "expected true or false"); return; }
    *out = j_[k].get<bool>();
  }
  /// Number times `scale` (edge unit -> SI).
  void Number(const char* k, double* out, double scale = 1.0) {
    known_.push_back(k);
    if (err_ || !j_.contains(k)) return;
    if (!j_[k].is_number() || !std::isfinite(j_[k].get<double>())) {
      err_ = BadInput(where_, 0, Key(k), "expected a finite number");
      return;
    }
    *out = j_[k].get<double>() * scale;
  }
  template <class I>
  void Integer(const char* k, I* out) {
    known_.push_back(k);
    if (err_ || !j_.contains(k)) return;
    if (!j_[k].is_number_integer()) { err_ = BadInput(where_, 0, Key(k), "expected an integer"); return; }
    *out = static_cast<I>(j_[k].get<int64_t>());
  }
  template <class E, size_t N>
  void Enum(const char* k, const EnumName<E> (&table)[N], E* out) {
    known_.push_back(k);
    if (err_ || !j_.contains(k)) return;
    std::string allowed;
    for (const auto& e : table) allowed += std::string(allowed.empty() ? "" : ", ") + e.name;
    if (!j_[k].is_string()) { err_ = BadInput(where_, 0, Key(k), "expected one of: " + allowed); return; }
    const std::string s = j_[k].get<std::string>();
    for (const auto& e : table) {
      if (s == e.name) { *out = e.value; return; }
    }
    err_ = BadInput(where_, 0, Key(k), "unknown value '" + s + "' (expected one of: " + allowed + ")");
  }
  /// A rate > 0, or the string "auto" (stored as 0).
  void RateOrAuto(const char* k, double* out) {
    known_.push_back(k);
    if (err_ || !j_.contains(k)) return;
    const json& v = j_[k];
    if (v.is_string() && v.get<std::string>() == "auto") { *out = 0.0; return; }
    if (!v.is_number() || !std::isfinite(v.get<double>()) || !(v.get<double>() > 0.0)) {
      err_ = BadInput(where_, 0, Key(k), "expected a rate > 0 or \"auto\"");
      return;
    }
    *out = v.get<double>();
  }
  void Known(const char* k) { known_.push_back(k); }
  [[nodiscard]] std::optional<Error> Finish() {
    if (err_) return err_;
    for (const auto& [key, val] : j_.items()) {
      bool ok = false;
      for (const char* k : known_) ok = ok || key == k;
      if (!ok) return BadInput(where_, 0, Key(key), "unknown key");
    }
    return std::nullopt;
  }

 private:
  const json& j_;
  std::string path_;
  const std::string& where_;
  std::vector<const char*> known_;
  std::optional<Error> err_;
};

bool Fail(std::string* why, const std::string& key, const std::string& msg) {
  if (why) *why = key + ": " + msg;
  return false;
}

constexpr double kGToMps2 = kStandardGravity_mps2;

}  // namespace

bool PrimaryProcessingConfig::IsValid(std::string* why) const {
  const auto& p = predictor;
  if (!(calibration.temperature_update_threshold_degC >= 0.0))
    return Fail(why, "calibration.temperature_update_threshold_degC", "must be >= 0");
  if (!(p.alpha > 0.0 && p.alpha <= 1.0)) return Fail(why, "predictor.alpha", "must be in (0, 1]");
  if (!(p.beta >= 0.0 && p.beta < 1.0)) return Fail(why, "predictor.beta", "must be in [0, 1)");
  // alpha-beta stability region 0 < alpha < 2, 0 < beta < 4 - 2 alpha holds within these ranges.
  if (!(p.slope_decay_during_fault >= 0.0 && p.slope_decay_during_fault <= 1.0))
    return Fail(why, "predictor.slope_decay_during_fault", "must be in [0, 1]");
  if (p.warmup_samples < 2) return Fail(why, "predictor.warmup_samples", "must be >= 2");
  if (!(p.noise_scale_time_constant_s > 0.0)) return Fail(why, "predictor.noise_scale_time_constant_s", "must be > 0");
  if (!(p.noise_scale_clip_sigma >= 1.0)) return Fail(why, "predictor.noise_scale_clip_sigma", "must be >= 1");
  if (!(p.gyro_noise_floor_radps > 0.0)) return Fail(why, "predictor.gyro_noise_floor_deg_per_s", "must be > 0");
  if (!(p.accel_noise_floor_mps2 > 0.0)) return Fail(why, "predictor.accel_noise_floor_mps2", "must be > 0");
  if (!(spike.false_alarm_probability > 0.0 && spike.false_alarm_probability < 0.5))
    return Fail(why, "spike.false_alarm_probability", "must be in (0, 0.5)");
  if (spike.max_length_samples < 1) return Fail(why, "spike.max_length_samples", "must be >= 1");
  if (stuck.min_samples < 2) return Fail(why, "stuck.min_samples", "must be >= 2");
  if (!(stuck.gyro_tolerance_radps >= 0.0)) return Fail(why, "stuck.gyro_tolerance_deg_per_s", "must be >= 0");
  if (!(stuck.accel_tolerance_mps2 >= 0.0)) return Fail(why, "stuck.accel_tolerance_mps2", "must be >= 0");
  if (!(stuck.false_alarm_probability > 0.0 && stuck.false_alarm_probability <= 1.0))
    return Fail(why, "stuck.false_alarm_probability", "must be in (0, 1]");
  if (!(stuck.run_length_window_runs >= 1.0 && stuck.run_length_window_runs <= 1e9))
    return Fail(why, "stuck.run_length_window_runs", "must be in [1, 1e9]");
  if (!(stuck.run_length_tail_factor >= 1.0 && stuck.run_length_tail_factor <= 1e3))
    return Fail(why, "stuck.run_length_tail_factor", "must be in [1, 1000]");
  if (!(dropout.gap_factor > 1.0)) return Fail(why, "dropout.gap_factor", "must be > 1");
  if (!(saturation.gyro_limit_radps >= 0.0)) return Fail(why, "saturation.gyro_limit_deg_per_s", "must be >= 0");
  if (!(saturation.accel_limit_mps2 >= 0.0)) return Fail(why, "saturation.accel_limit_g", "must be >= 0");
  if (!(saturation.relative_margin >= 0.0 && saturation.relative_margin < 0.5))
    return Fail(why, "saturation.relative_margin", "must be in [0, 0.5)");
  if (!(step.cusum_drift_sigma >= 0.0)) return Fail(why, "step.cusum_drift_sigma", "must be >= 0");
  if (!(step.cusum_threshold_sigma > 0.0)) return Fail(why, "step.cusum_threshold_sigma", "must be > 0");
  if (!(step.merge_window_s >= 0.0 && step.merge_window_s <= 3600.0))
    return Fail(why, "step.merge_window_s", "must be in [0, 3600]");
  if (gof.window_samples < 16 || gof.window_samples > (1 << 24))
    return Fail(why, "goodness_of_fit.window_samples", "must be in [16, 2^24]");
  if (gof.bins < 2 || gof.bins > kMaxGofBins) return Fail(why, "goodness_of_fit.bins", "must be in [2, 64]");
  if (gof.window_samples < 5 * gof.bins)
    return Fail(why, "goodness_of_fit.window_samples", "must be >= 5 * bins (expected count per bin >= 5)");
  if (!(gof.false_alarm_probability >= 2e-9 && gof.false_alarm_probability <= 0.5))
    return Fail(why, "goodness_of_fit.false_alarm_probability", "must be in [2e-9, 0.5]");
  if (smoothing.order != 1 && smoothing.order != 2) return Fail(why, "smoothing.order", "must be 1 or 2");
  if (!(smoothing.alpha > 0.0 && smoothing.alpha <= 1.0)) return Fail(why, "smoothing.alpha", "must be in (0, 1]");
  if (!(smoothing.q_over_r_level > 0.0)) return Fail(why, "smoothing.q_over_r_level", "must be > 0");
  if (!(smoothing.q_over_r_slope >= 0.0)) return Fail(why, "smoothing.q_over_r_slope", "must be >= 0");
  if (!(decimation.nav_rate_hz >= 0.0) || !std::isfinite(decimation.nav_rate_hz))
    return Fail(why, "decimation.nav_rate_hz", "must be > 0 or \"auto\"");
  if (!(decimation.nominal_rate_tolerance > 0.0 && decimation.nominal_rate_tolerance <= 0.05))
    return Fail(why, "decimation.nominal_rate_tolerance", "must be in (0, 0.05]");
  if (fault_log.capacity < 0) return Fail(why, "fault_log.capacity", "must be >= 0");
  return true;
}

Expected<PrimaryProcessingConfig> PrimaryProcessingConfigFromJson(const json& j, const std::string& where) {
  PrimaryProcessingConfig c;
  Section root(j, "", where);
  if (auto e = root.Check()) return *e;
  root.Bool("robust_filter_enabled", &c.robust_filter_enabled);

  // Each sub-section: parse known keys, then reject unknown ones by name.
  auto sub = [&](const char* name, auto&& body) -> std::optional<Error> {
    root.Known(name);
    if (!j.contains(name)) return std::nullopt;
    Section s(j[name], name, where);
    if (auto e = s.Check()) return e;
    body(s);
    return s.Finish();
  };
  std::optional<Error> err;
  auto run = [&](const char* name, auto&& body) {
    if (!err) err = sub(name, body);
  };
  run("calibration", [&](Section& s) {
    s.Bool("enabled", &c.calibration.enabled);
    s.Number("temperature_update_threshold_degC", &c.calibration.temperature_update_threshold_degC);
  });
  run("predictor", [&](Section& s) {
    auto& p = c.predictor;
    s.Enum("model", kPredictorModels, &p.model);
    s.Number("alpha", &p.alpha);
    s.Number("beta", &p.beta);
    s.Number("slope_decay_during_fault", &p.slope_decay_during_fault);
    s.Integer("warmup_samples", &p.warmup_samples);
    s.Number("noise_scale_time_constant_s", &p.noise_scale_time_constant_s);
    s.Number("noise_scale_clip_sigma", &p.noise_scale_clip_sigma);
    s.Number("gyro_noise_floor_deg_per_s", &p.gyro_noise_floor_radps, kDegToRad);
    s.Number("accel_noise_floor_mps2", &p.accel_noise_floor_mps2);
  });
  run("spike", [&](Section& s) {
    s.Bool("enabled", &c.spike.enabled);
    s.Number("false_alarm_probability", &c.spike.false_alarm_probability);
    s.Integer("max_length_samples", &c.spike.max_length_samples);
    s.Enum("action", kCounteractions, &c.spike.action);
  });
  run("stuck", [&](Section& s) {
    s.Bool("enabled", &c.stuck.enabled);
    s.Integer("min_samples", &c.stuck.min_samples);
    s.Number("false_alarm_probability", &c.stuck.false_alarm_probability);
    s.Number("run_length_window_runs", &c.stuck.run_length_window_runs);
    s.Number("run_length_tail_factor", &c.stuck.run_length_tail_factor);
    s.Number("gyro_tolerance_deg_per_s", &c.stuck.gyro_tolerance_radps, kDegToRad);
    s.Number("accel_tolerance_mps2", &c.stuck.accel_tolerance_mps2);
    s.Enum("action", kCounteractions, &c.stuck.action);
  });
  run("dropout", [&](Section& s) {
    s.Bool("enabled", &c.dropout.enabled);
    s.Number("gap_factor", &c.dropout.gap_factor);
    s.Enum("action", kCounteractions, &c.dropout.action);
  });
  run("saturation", [&](Section& s) {
    s.Bool("enabled", &c.saturation.enabled);
    s.Number("gyro_limit_deg_per_s", &c.saturation.gyro_limit_radps, kDegToRad);
    s.Number("accel_limit_g", &c.saturation.accel_limit_mps2, kGToMps2);
    s.Number("relative_margin", &c.saturation.relative_margin);
    s.Enum("action", kCounteractions, &c.saturation.action);
  });
  run("step", [&](Section& s) {
    s.Bool("enabled", &c.step.enabled);
    s.Number("cusum_drift_sigma", &c.step.cusum_drift_sigma);
    s.Number("cusum_threshold_sigma", &c.step.cusum_threshold_sigma);
    s.Number("merge_window_s", &c.step.merge_window_s);
  });
  run("goodness_of_fit", [&](Section& s) {
    s.Bool("enabled", &c.gof.enabled);
    s.Integer("window_samples", &c.gof.window_samples);
    s.Integer("bins", &c.gof.bins);
    s.Number("false_alarm_probability", &c.gof.false_alarm_probability);
  });
  run("smoothing", [&](Section& s) {
    auto& m = c.smoothing;
    s.Bool("enabled", &m.enabled);
    s.Enum("structure", kSmootherStructures, &m.structure);
    s.Integer("order", &m.order);
    s.Number("alpha", &m.alpha);
    s.Number("q_over_r_level", &m.q_over_r_level);
    s.Number("q_over_r_slope", &m.q_over_r_slope);
    s.Bool("apply_to_navigation", &m.apply_to_navigation);
  });
  run("decimation", [&](Section& s) {
    s.RateOrAuto("nav_rate_hz", &c.decimation.nav_rate_hz);
    s.Number("nominal_rate_tolerance", &c.decimation.nominal_rate_tolerance);
    s.Enum("rate_integration", kRateIntegrations, &c.decimation.rate_integration);
    s.Enum("coning_sculling", kConingSculling, &c.decimation.coning_sculling);
  });
  run("fault_log", [&](Section& s) { s.Integer("capacity", &c.fault_log.capacity); });
  if (err) return *err;
  if (auto e = root.Finish()) return *e;

  std::string why;
  if (!c.IsValid(&why)) {
    const auto colon = why.find(':');
    return BadInput(where, 0, why.substr(0, colon), colon == std::string::npos ? why : why.substr(colon + 2));
  }
  return c;
}

json ToJson(const PrimaryProcessingConfig& c) {
  json j;
  j["robust_filter_enabled"] = c.robust_filter_enabled;
  j["calibration"] = {{"enabled", c.calibration.enabled},
                      {"temperature_update_threshold_degC", c.calibration.temperature_update_threshold_degC}};
  const auto& p = c.predictor;
  j["predictor"] = {{"model", NameOf(kPredictorModels, p.model)},
                    {"alpha", p.alpha},
                    {"beta", p.beta},
                    {"slope_decay_during_fault", p.slope_decay_during_fault},
                    {"warmup_samples", p.warmup_samples},
                    {"noise_scale_time_constant_s", p.noise_scale_time_constant_s},
                    {"noise_scale_clip_sigma", p.noise_scale_clip_sigma},
                    {"gyro_noise_floor_deg_per_s", p.gyro_noise_floor_radps / kDegToRad},
                    {"accel_noise_floor_mps2", p.accel_noise_floor_mps2}};
  j["spike"] = {{"enabled", c.spike.enabled},
                {"false_alarm_probability", c.spike.false_alarm_probability},
                {"max_length_samples", c.spike.max_length_samples},
                {"action", NameOf(kCounteractions, c.spike.action)}};
  j["stuck"] = {{"enabled", c.stuck.enabled},
                {"min_samples", c.stuck.min_samples},
                {"false_alarm_probability", c.stuck.false_alarm_probability},
                {"run_length_window_runs", c.stuck.run_length_window_runs},
                {"run_length_tail_factor", c.stuck.run_length_tail_factor},
                {"gyro_tolerance_deg_per_s", c.stuck.gyro_tolerance_radps / kDegToRad},
                {"accel_tolerance_mps2", c.stuck.accel_tolerance_mps2},
                {"action", NameOf(kCounteractions, c.stuck.action)}};
  j["dropout"] = {{"enabled", c.dropout.enabled},
                  {"gap_factor", c.dropout.gap_factor},
                  {"action", NameOf(kCounteractions, c.dropout.action)}};
  j["saturation"] = {{"enabled", c.saturation.enabled},
                     {"gyro_limit_deg_per_s", c.saturation.gyro_limit_radps / kDegToRad},
                     {"accel_limit_g", c.saturation.accel_limit_mps2 / kGToMps2},
                     {"relative_margin", c.saturation.relative_margin},
                     {"action", NameOf(kCounteractions, c.saturation.action)}};
  j["step"] = {{"enabled", c.step.enabled},
               {"cusum_drift_sigma", c.step.cusum_drift_sigma},
               {"cusum_threshold_sigma", c.step.cusum_threshold_sigma},
               {"merge_window_s", c.step.merge_window_s}};
  j["goodness_of_fit"] = {{"enabled", c.gof.enabled},
                          {"window_samples", c.gof.window_samples},
                          {"bins", c.gof.bins},
                          {"false_alarm_probability", c.gof.false_alarm_probability}};
  const auto& m = c.smoothing;
  j["smoothing"] = {{"enabled", m.enabled},
                    {"structure", NameOf(kSmootherStructures, m.structure)},
                    {"order", m.order},
                    {"alpha", m.alpha},
                    {"q_over_r_level", m.q_over_r_level},
                    {"q_over_r_slope", m.q_over_r_slope},
                    {"apply_to_navigation", m.apply_to_navigation}};
  j["decimation"] = {{"nav_rate_hz", c.decimation.nav_rate_hz == 0.0 ? json("auto") : json(c.decimation.nav_rate_hz)},
                     {"nominal_rate_tolerance", c.decimation.nominal_rate_tolerance},
                     {"rate_integration", NameOf(kRateIntegrations, c.decimation.rate_integration)},
                     {"coning_sculling", NameOf(kConingSculling, c.decimation.coning_sculling)}};
  j["fault_log"] = {{"capacity", c.fault_log.capacity}};
  return j;
}

}  // namespace sinsid::sensor
