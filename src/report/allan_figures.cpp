// Figures of an Allan output folder (`sinsid allan -o DIR`: allan.json,
// allan_<channel>.csv; docs/noise.md): per channel the overlapping Allan
// deviation with its confidence band, the fitted model and each fitted noise
// term as a line, log-log (docs/report.md §3).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

#include "report/json_check.hpp"
#include "report/report_internal.hpp"

namespace sinsid::report::internal {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;
const char* kTermColor[] = {"#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f"};

std::string Fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// Display units: gyro deg/h, accelerometer ug (datasheet units, docs/noise.md §3).
double DisplayPerSi(bool gyro) { return gyro ? 1.0 / kDegPerHToRadPerS : 1.0 / kUgToMps2; }
const char* DisplayUnit(bool gyro) { return gyro ? "deg/h" : "ug"; }

double Value(const json& term, const char* key) {
  if (!term.contains(key)) return kNaN;
  const json& v = term[key];
  if (v.is_object() && v.contains("value") && v["value"].is_number()) return v["value"].get<double>();
  return v.is_number() ? v.get<double>() : kNaN;
}

/// The SI key of each term kind (gyro, accelerometer) in allan.json.
const char* SiKey(const std::string& kind, bool gyro) {
  if (kind == "quantization") return gyro ? "Q_rad" : "Q_m_per_s";
  if (kind == "white") return gyro ? "N_rad_per_sqrt_s" : "N_m_per_s_per_sqrt_s";
  if (kind == "bias_instability") return gyro ? "B_rad_per_s" : "B_m_per_s2";
  if (kind == "rate_random_walk") return gyro ? "K_rad_per_s_per_sqrt_s" : "K_m_per_s2_per_sqrt_s";
  if (kind == "rate_ramp") return gyro ? "R_rad_per_s2" : "R_m_per_s3";
  if (kind == "gauss_markov") return gyro ? "sigma_rad_per_s" : "sigma_m_per_s2";
  return nullptr;
}

/// Legend label with the term's value in datasheet units.
std::string TermLabel(const json& t, bool gyro) {
  const std::string k = t.value("kind", std::string("?"));
  auto vs = [&](const char* key, const char* unit) {
    const json& v = t.contains(key) ? t[key] : json();
    std::string s = Fmt("%.3g", Value(t, key));
    if (v.is_object() && v.contains("sigma") && v["sigma"].is_number() && v["sigma"].get<double>() > 0) {
      s += " +- " + Fmt("%.2g", v["sigma"].get<double>());
    }
    return s + " " + unit;
  };
  std::string l;
  if (k == "quantization") l = gyro ? "quantization Q = " + vs("Q_arcsec", "arcsec") : "quantization Q = " + vs("Q_m_per_s", "m/s");
  else if (k == "white") l = gyro ? "ARW N = " + vs("arw_deg_per_sqrt_h", "deg/sqrt(h)") : "VRW N = " + vs("vrw_ug_per_sqrt_hz", "ug/sqrt(Hz)");
  else if (k == "bias_instability") l = "bias instability B = " + vs(gyro ? "B_deg_per_h" : "B_ug", gyro ? "deg/h" : "ug");
  else if (k == "rate_random_walk") l = "RRW K = " + vs(gyro ? "rrw_deg_per_h_per_sqrt_h" : "rrw_ug_per_sqrt_h", gyro ? "deg/h/sqrt(h)" : "ug/sqrt(h)");
  else if (k == "rate_ramp") l = "rate ramp R = " + vs(gyro ? "R_deg_per_h2" : "R_ug_per_h", gyro ? "deg/h^2" : "ug/h");
  else if (k == "gauss_markov") l = "Gauss-Markov tau = " + vs("tau_s", "s") + ", sigma = " + vs(gyro ? "sigma_deg_per_h" : "sigma_ug", gyro ? "deg/h" : "ug");
  else l = k;
  if (t.value("at_bound", false)) l += " (at bound)";
  return l;
}

Status CheckTerms(const JsonFile& f, const json& terms, const std::string& at, bool gyro) {
  for (size_t k = 0; k < terms.size(); ++k) {
    const std::string a = at + "[" + std::to_string(k) + "]";
    if (Status s = f.Need(terms[k], a, "kind", JType::kString); !s) return s;
    const std::string kind = terms[k]["kind"].get<std::string>();
    const char* key = SiKey(kind, gyro);
    if (key == nullptr) return BadInput(f.path, 0, a + ".kind", "unknown noise term '" + kind + "'");
    if (Status s = f.Need(terms[k], a, key, JType::kObject); !s) return s;
    if (Status s = f.Need(terms[k][key], a + "." + key, "value", JType::kNumber); !s) return s;
    if (kind == "gauss_markov") {
      if (Status s = f.Need(terms[k], a, "tau_s", JType::kObject); !s) return s;
      if (Status s = f.Need(terms[k]["tau_s"], a + ".tau_s", "value", JType::kNumber); !s) return s;
    }
  }
  return {};
}

FigureDefT<AllanRun> AdevDef(size_t ch, bool ieee) {
  const std::string fit = ieee ? "ieee_fit" : "gm_fit";
  return {"", "", "", [ch, ieee, fit](const AllanRun& r, ColumnStore& cs) -> Expected<FigureResult> {
            const AllanChannel& c = r.channels[ch];
            const double k = DisplayPerSi(c.gyro);
            const std::string id = "adev_" + c.name + (ieee ? "_ieee" : "_gm");
            const auto& tc = c.curve.num[*c.curve.Find("tau_s")];
            const double tau0 = 1.0 / r.rate_hz;
            auto scaled = [&](const char* col) {
              std::vector<double> v = c.curve.num[*c.curve.Find(col)];
              for (double& x : v) x = x > 0 ? x * k : kNaN;  // log axis: non-positive values are gaps
              return v;
            };
            const std::string p = "allan." + c.name + ".";
            if (Status s = cs.Add(p + "tau", tc, 1e-9); !s) return s.error();
            // Relative resolution on a log axis: quantize ln-spaced values finely enough.
            double lo = std::numeric_limits<double>::infinity();
            for (double x : scaled("adev")) {
              if (std::isfinite(x)) lo = std::min(lo, x);
            }
            const double res = std::isfinite(lo) ? lo * 1e-5 : 1e-12;
            for (const char* col : {"adev", "adev_lo", "adev_hi", "model_ieee", "model_gm"}) {
              if (Status s = cs.Add(p + col, scaled(col), res); !s) return s.error();
            }
            const std::string sensor = c.gyro ? "Gyro" : "Accelerometer";
            const json& fj = c.meta[fit];
            const double chi2 = fj.contains("chi2_per_dof") && fj["chi2_per_dof"].is_number() ? fj["chi2_per_dof"].get<double>() : kNaN;
            const double conf = c.meta.contains("confidence") && c.meta["confidence"].is_number() ? c.meta["confidence"].get<double>() : kNaN;
            json f = FigureSpec(id, "time",
                                sensor + " " + c.meta.value("axis", std::string("?")) + ": Allan deviation with " +
                                    (ieee ? "the IEEE Std 952 noise terms" : "the white + Gauss-Markov model (filter model)"),
                                "cluster time tau (s)", std::string("Allan deviation (") + DisplayUnit(c.gyro) + ")",
                                "Overlapping ADEV of " + std::to_string(c.meta.value("n_samples", 0)) + " samples at " +
                                    Fmt("%.6g", r.rate_hz) + " Hz; band: " + Fmt("%.1f", conf * 100.0) +
                                    " % confidence interval (chi-square, EDF of NIST SP 1065). Dashed: each fitted term, "
                                    "solid: their sum (chi2/dof " + Fmt("%.3g", chi2) + "). " +
                                    (ieee ? "Slopes: Q -1, N -1/2, B 0, K +1/2, R +1."
                                          : "The slowest Gauss-Markov term is the filter's drift / bias state (paper Eq. 9)."));
            f["xlog"] = true;
            f["ylog"] = true;
            f["sync"] = "allan";
            f["height"] = 320;
            f["series"].push_back(SeriesSpec("ADEV", p + "tau", p + "adev", "#1f77b4", true));
            f["series"].push_back(SeriesSpec("upper bound", p + "tau", p + "adev_hi", "#9ecae1"));
            f["series"].push_back(SeriesSpec("lower bound", p + "tau", p + "adev_lo", "#9ecae1"));
            f["bands"] = json::array({{{"hi", 1}, {"lo", 2}}});
            f["series"].push_back(SeriesSpec(ieee ? "IEEE model (sum of terms)" : "white + GM model (sum of terms)", p + "tau",
                                             p + (ieee ? "model_ieee" : "model_gm"), "#d62728"));
            const json& terms = fj["terms"];
            for (size_t t = 0; t < terms.size(); ++t) {
              std::vector<double> v(tc.size());
              for (size_t i = 0; i < tc.size(); ++i) {
                const double a = TermAdev(terms[t], tc[i] / tau0, tau0) * k;
                // Terms far below the measured curve are outside the plot (log axis).
                v[i] = a > lo * 1e-2 ? a : kNaN;
              }
              const std::string name = p + fit + "." + std::to_string(t);
              if (Status s = cs.Add(name, v, res); !s) return s.error();
              json sj = SeriesSpec(TermLabel(terms[t], c.gyro), p + "tau", name, kTermColor[t % 7], false, true);
              f["series"].push_back(sj);
            }
            return Show(f);
          }};
}

Expected<FigureResult> TermsTable(const AllanRun& r, ColumnStore&) {
  json rows = json::array();
  for (const auto& c : r.channels) {
    for (const char* fit : {"ieee_fit", "gm_fit"}) {
      const json& fj = c.meta[fit];
      for (const auto& t : fj["terms"]) {
        rows.push_back({c.name, std::string(fit) == "ieee_fit" ? "IEEE" : "white + GM", TermLabel(t, c.gyro),
                        fj.contains("chi2_per_dof") && fj["chi2_per_dof"].is_number() ? Fmt("%.3g", fj["chi2_per_dof"].get<double>())
                                                                                        : std::string("?")});
      }
    }
  }
  if (rows.empty()) return Omit("allan.json has no fitted terms");
  json f = FigureSpec("terms", "table", "Fitted noise terms per channel", "", "",
                      "Values +- 1 sigma of the fit; the conversions to filter units are in allan.json (key conversion) "
                      "and noise-priors.json.");
  f["header"] = {"channel", "fit", "term", "chi2/dof"};
  f["rows"] = rows;
  f["series"].push_back({{"label", "terms"}, {"n", rows.size()}});
  return Show(f);
}

}  // namespace

double TermAdev(const json& term, double m, double tau0_s) {
  const std::string kind = term.value("kind", std::string());
  const bool gyro = term.contains("Q_rad") || term.contains("N_rad_per_sqrt_s") || term.contains("B_rad_per_s") ||
                    term.contains("K_rad_per_s_per_sqrt_s") || term.contains("R_rad_per_s2") || term.contains("sigma_rad_per_s");
  const char* key = SiKey(kind, gyro);
  if (key == nullptr) return kNaN;
  const double v = Value(term, key), tau = m * tau0_s;
  double avar = kNaN;
  // docs/noise.md §2 (IEEE Std 952-1997 Annex C; exact for the sampled process).
  if (kind == "quantization") avar = 3.0 * v * v / (tau * tau);
  else if (kind == "white") avar = v * v / tau;
  else if (kind == "bias_instability") avar = 2.0 * std::log(2.0) / kPi * v * v;
  else if (kind == "rate_random_walk") avar = v * v * tau0_s * (2.0 * m * m + 1.0) / (6.0 * m);
  else if (kind == "rate_ramp") avar = 0.5 * v * v * tau * tau;
  else if (kind == "gauss_markov") {
    // Sampled AR(1), phi = exp(-tau0/tau_c): Var(block mean) - Cov(adjacent block means).
    const double tc = Value(term, "tau_s");
    const double x = tau0_s / tc, u = -std::expm1(-x), phi = 1.0 - u, one_m = -std::expm1(-m * x);
    const double vb = m + 2.0 * phi * (m * u - one_m) / (u * u), cb = phi * one_m * one_m / (u * u);
    avar = v * v * (vb - cb) / (m * m);
  }
  return avar >= 0 ? std::sqrt(avar) : kNaN;
}

Expected<AllanRun> ReadAllanRun(const std::string& dir) {
  const fs::path d(dir);
  auto j = ReadJsonFile((d / "allan.json").string());
  if (!j) return j.error();
  const JsonFile& f = *j;
  const json& r = f.root;
  if (Status s = f.Need(r, "", "format", JType::kString); !s) return s.error();
  if (r["format"] != "sinsid-allan") return BadInput(f.path, 0, "format", "'" + r["format"].get<std::string>() + "': not sinsid-allan");
  if (Status s = f.Need(r, "", "version", JType::kInteger); !s) return s.error();
  if (r["version"] != 1) return BadInput(f.path, 0, "version", "unsupported version (this report reads 1)");
  if (Status s = f.Need(r, "", "rate_hz", JType::kNumber); !s) return s.error();
  if (!(r["rate_hz"].get<double>() > 0)) return BadInput(f.path, 0, "rate_hz", "must be > 0");
  if (Status s = f.Need(r, "", "channels", JType::kArray); !s) return s.error();
  if (r["channels"].empty()) return BadInput(f.path, 0, "channels", "no channel: nothing to report");
  AllanRun run;
  run.dir = dir;
  run.rate_hz = r["rate_hz"].get<double>();
  std::string missing;
  for (size_t i = 0; i < r["channels"].size(); ++i) {
    const json& c = r["channels"][i];
    const std::string a = "channels[" + std::to_string(i) + "]";
    for (const char* k : {"name", "sensor", "axis", "unit"}) {
      if (Status s = f.Need(c, a, k, JType::kString); !s) return s.error();
    }
    const std::string sensor = c["sensor"].get<std::string>(), unit = c["unit"].get<std::string>();
    if (sensor != "gyro" && sensor != "accel") return BadInput(f.path, 0, a + ".sensor", "expected gyro or accel");
    const bool gyro = sensor == "gyro";
    if (unit != (gyro ? "rad/s" : "m/s^2")) return BadInput(f.path, 0, a + ".unit", "'" + unit + "': expected " + (gyro ? "rad/s" : "m/s^2"));
    for (const char* fit : {"ieee_fit", "gm_fit"}) {
      if (Status s = f.Need(c, a, fit, JType::kObject); !s) return s.error();
      if (Status s = f.Need(c[fit], a + "." + fit, "terms", JType::kArray); !s) return s.error();
      if (Status s = CheckTerms(f, c[fit]["terms"], a + "." + fit + ".terms", gyro); !s) return s.error();
    }
    const std::string name = c["name"].get<std::string>();
    if (name.find('/') != std::string::npos || name.find("..") != std::string::npos) {
      return BadInput(f.path, 0, a + ".name", "'" + name + "' is not a plain channel name");
    }
    AllanChannel ch;
    ch.meta = c;
    ch.name = name;
    ch.gyro = gyro;
    const fs::path csv = d / ("allan_" + name + ".csv");
    if (!fs::exists(csv)) {
      missing += std::string(missing.empty() ? "" : ", ") + csv.filename().string();
      run.channels.push_back(std::move(ch));
      continue;
    }
    auto t = ReadCsv(csv.string(), {"tau_s", "adev", "adev_lo", "adev_hi", "model_ieee", "model_gm"});
    if (!t) return t.error();
    const auto& tau = t->num[*t->Find("tau_s")];
    for (size_t k = 0; k < tau.size(); ++k) {
      if (!(tau[k] > 0) || (k > 0 && !(tau[k] > tau[k - 1]))) {
        return BadInput(csv.string(), static_cast<int64_t>(k) + 2, "tau_s", "cluster times must be positive and increasing");
      }
    }
    if (tau.empty()) return BadInput(csv.string(), 2, "", "no Allan points");
    ch.curve = std::move(*t);
    run.channels.push_back(std::move(ch));
  }
  if (!missing.empty()) return IoError(dir, "incomplete allan output folder: missing " + missing);
  run.allan = std::move(j->root);
  return run;
}

std::vector<FigureDefT<AllanRun>> AllanFigures(const AllanRun& r) {
  std::vector<FigureDefT<AllanRun>> d;
  for (size_t c = 0; c < r.channels.size(); ++c) {
    for (bool ieee : {true, false}) {
      auto def = AdevDef(c, ieee);
      const AllanChannel& ch = r.channels[c];
      def.id = "adev_" + ch.name + (ieee ? "_ieee" : "_gm");
      def.group = ch.gyro ? "Gyro Allan deviation" : "Accelerometer Allan deviation";
      def.title = ch.name + (ieee ? ": IEEE terms" : ": white + Gauss-Markov");
      d.push_back(std::move(def));
    }
  }
  d.push_back({"terms", "Fitted terms", "Fitted noise terms", TermsTable});
  return d;
}

nlohmann::json AllanSummaryTable(const AllanRun& r, const std::string& tool_version) {
  json rows = json::array();
  auto add = [&](const std::string& k, const std::string& v) { rows.push_back({k, v}); };
  std::string inputs;
  for (const auto& i : r.allan.value("inputs", json::array())) {
    if (i.is_string()) inputs += (inputs.empty() ? "" : "; ") + i.get<std::string>();
  }
  add("Static record", inputs.empty() ? "?" : inputs);
  add("Sample rate", Fmt("%.6g Hz", r.rate_hz));
  for (const auto& c : r.channels) {
    const json& m = c.meta;
    const size_t n = m.value("n_samples", size_t{0});
    std::string robust = "classical";
    if (m.contains("robust") && m["robust"].value("enabled", false)) {
      robust = "robust (" + std::to_string(m["robust"].value("replaced", 0)) + " samples replaced)";
    }
    char buf[256];
    std::snprintf(buf, sizeof buf, "%zu samples (%.1f s), %zu cluster times %.3g .. %.3g s, %s", n,
                  static_cast<double>(n) / r.rate_hz, c.curve.rows(), c.curve.num[*c.curve.Find("tau_s")].front(),
                  c.curve.num[*c.curve.Find("tau_s")].back(), robust.c_str());
    add("Channel " + c.name, buf);
  }
  for (const auto& n : r.allan.value("notes", json::array())) {
    if (n.is_string()) add("Note", n.get<std::string>());
  }
  add("Report tool", "sinsid " + tool_version);
  return rows;
}

}  // namespace sinsid::report::internal
