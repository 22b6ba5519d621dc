// Figures of a replay output folder (docs/report.md §2), numbered after the
// source paper (Chernodarov et al. 2010, Figs. 4-19) where it has one.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>

#include "report/encode.hpp"
#include "report/report_internal.hpp"
#include "sinsid/earth/earth.hpp"
#include "sinsid/sensor/primary_processing.hpp"

namespace sinsid::report::internal {
namespace {

using nlohmann::json;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const char* kAxisColor[3] = {"#1f77b4", "#2ca02c", "#d62728"};
const char* kAxisName[3] = {"x", "y", "z"};
const char* kTruthColor = "#222222";
const char* kGnssColor = "#ff7f0e";
const char* kOutageColor = "#d62728";

Expected<const std::vector<double>*> Num(const CsvTable& t, const std::string& name) {
  auto c = t.Find(name);
  if (!c) return c.error();
  const auto& v = t.num[*c];
  for (size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) return BadInput(t.path, static_cast<int64_t>(i) + 2, name, "not a finite number");
  }
  return &v;
}
#define SINSID_COL(var, table, name)       \
  auto var##_e = Num(table, name);         \
  if (!var##_e) return var##_e.error();    \
  const std::vector<double>& var = **var##_e

json Figure(const std::string& id, const std::string& title, const std::string& paper, const std::string& ylabel,
            const std::string& note = "") {
  json f;
  f["id"] = id;
  f["type"] = "time";
  f["title"] = title;
  f["paper"] = paper;
  f["xlabel"] = "time (s)";
  f["ylabel"] = ylabel;
  f["series"] = json::array();
  f["shade_outages"] = true;
  if (!note.empty()) f["note"] = note;
  return f;
}
json Series(const std::string& label, const std::string& x, const std::string& y, const std::string& color,
            bool points = false, bool dashed = false) {
  json s = {{"label", label}, {"x", x}, {"y", y}, {"color", color}};
  if (points) s["points"] = true;
  if (dashed) s["dash"] = true;
  return s;
}

bool InOutage(const ReplayRun& r, double t) {
  for (const auto& [a, b] : r.outages_s) {
    if (t >= a && t < b) return true;
  }
  return false;
}

struct LocalEn {
  double e_per_rad, n_per_rad, lat0, lon0;
  LocalEn(double lat0_rad, double lon0_rad, double h0_m) : lat0(lat0_rad), lon0(lon0_rad) {
    // Local tangent plane at the first navigation epoch (flat-Earth display
    // coordinates: m per radian from the WGS-84 radii of curvature).
    const auto rr = earth::RadiiOfCurvature(earth::Ellipsoid::Wgs84(), lat0_rad);
    e_per_rad = (rr.R_prime_vertical_m + h0_m) * std::cos(lat0_rad);
    n_per_rad = rr.R_meridian_m + h0_m;
  }
  [[nodiscard]] double E(double lon_rad) const { return (lon_rad - lon0) * e_per_rad; }
  [[nodiscard]] double N(double lat_rad) const { return (lat_rad - lat0) * n_per_rad; }
};

/// Linear interpolation of y(t) on ascending t; NaN outside.
double Interp(const std::vector<double>& t, const std::vector<double>& y, double tq) {
  if (t.empty() || tq < t.front() || tq > t.back()) return kNaN;
  const size_t j = static_cast<size_t>(std::lower_bound(t.begin(), t.end(), tq) - t.begin());
  if (j == 0) return y[0];
  const double w = (tq - t[j - 1]) / (t[j] - t[j - 1]);
  return y[j - 1] + w * (y[j] - y[j - 1]);
}
size_t Nearest(const std::vector<double>& t, double tq) {
  size_t j = static_cast<size_t>(std::lower_bound(t.begin(), t.end(), tq) - t.begin());
  if (j >= t.size()) return t.size() - 1;
  if (j > 0 && tq - t[j - 1] < t[j] - tq) --j;
  return j;
}

/// GNSS epochs on the drive time base with the INS interpolated to them.
struct GnssVsIns {
  std::vector<double> t, e, n, ve, vn, ds, dve, dvn;
  std::vector<bool> withheld;
};
Expected<GnssVsIns> CompareGnss(const ReplayRun& r) {
  GnssVsIns g;
  SINSID_COL(t, r.nav, "time_s");
  SINSID_COL(lat, r.nav, "lat_deg");
  SINSID_COL(lon, r.nav, "lon_deg");
  SINSID_COL(h, r.nav, "h_m");
  SINSID_COL(ve, r.nav, "ve_mps");
  SINSID_COL(vn, r.nav, "vn_mps");
  SINSID_COL(hd, r.nav, "heading_deg");
  SINSID_COL(pt, r.nav, "pitch_deg");
  SINSID_COL(rl, r.nav, "roll_deg");
  const LocalEn en(r.lat0_rad, r.lon0_rad, r.h0_m);
  Vec3 lever_b_m = r.drive->meta.lever_arm_b_m;
  if (r.config.contains("gnss_lever_arm_b_m") && r.config["gnss_lever_arm_b_m"].is_array() &&
      r.config["gnss_lever_arm_b_m"].size() == 3) {
    const auto& l = r.config["gnss_lever_arm_b_m"];
    lever_b_m = Vec3(l[0].get<double>(), l[1].get<double>(), l[2].get<double>());
  }
  const auto ell = earth::Ellipsoid::Wgs84();
  for (const auto& fix : r.drive->gnss) {
    const double ts = NsToS(fix.t_ns);
    g.t.push_back(ts);
    g.e.push_back(en.E(fix.lon_rad));
    g.n.push_back(en.N(fix.lat_rad));
    g.ve.push_back(fix.has_velocity ? fix.v_enu_mps.x() : kNaN);
    g.vn.push_back(fix.has_velocity ? fix.v_enu_mps.y() : kNaN);
    g.withheld.push_back(InOutage(r, ts));
    const double la = Interp(t, lat, ts), lo = Interp(t, lon, ts);
    if (!std::isfinite(la)) {
      g.ds.push_back(kNaN), g.dve.push_back(kNaN), g.dvn.push_back(kNaN);
      continue;
    }
    // INS at the antenna, as the replay scores outages: p_ant = p + R_n_b l_b.
    const size_t k = Nearest(t, ts);
    const Mat3 R_n_b = R_n_b_FromEuler({hd[k] * kDegToRad, pt[k] * kDegToRad, rl[k] * kDegToRad});
    const Vec3 l_n = R_n_b * lever_b_m;
    const double lat_rad = la * kDegToRad, hh = Interp(t, h, ts);
    const auto rr = earth::RadiiOfCurvature(ell, lat_rad);
    const double lat_ant = lat_rad + l_n.y() / (rr.R_meridian_m + hh);
    const double lon_ant = lo * kDegToRad + l_n.x() / ((rr.R_prime_vertical_m + hh) * std::cos(lat_rad));
    g.ds.push_back(earth::CircularErrorPaper_m(lat_ant, lon_ant, fix.lat_rad, fix.lon_rad));
    g.dve.push_back(fix.has_velocity ? Interp(t, ve, ts) - fix.v_enu_mps.x() : kNaN);
    g.dvn.push_back(fix.has_velocity ? Interp(t, vn, ts) - fix.v_enu_mps.y() : kNaN);
  }
  return g;
}

Status AddTruthColumns(const ReplayRun& r, ColumnStore& cs) {
  if (!r.truth || r.truth->empty() || cs.Has("truth.t")) return {};
  const auto& tr = *r.truth;
  const LocalEn en(r.lat0_rad, r.lon0_rad, r.h0_m);
  std::vector<double> e, n, ve, vn, hd, pt, rl;
  for (size_t i = 0; i < tr.t_s.size(); ++i) {
    e.push_back(en.E(tr.position[i].lon_rad));
    n.push_back(en.N(tr.position[i].lat_rad));
    ve.push_back(tr.v_enu_mps[i].x());
    vn.push_back(tr.v_enu_mps[i].y());
    hd.push_back(tr.euler_deg[i].x());
    pt.push_back(tr.euler_deg[i].y());
    rl.push_back(tr.euler_deg[i].z());
  }
  if (Status st = cs.Add("truth.t", tr.t_s, 1e-6); !st) return st;
  if (Status st = cs.Add("truth.e", e, 1e-3); !st) return st;
  if (Status st = cs.Add("truth.n", n, 1e-3); !st) return st;
  if (Status st = cs.Add("truth.ve", ve, 1e-4); !st) return st;
  if (Status st = cs.Add("truth.vn", vn, 1e-4); !st) return st;
  if (Status st = cs.Add("truth.heading", hd, 1e-5); !st) return st;
  if (Status st = cs.Add("truth.pitch", pt, 1e-5); !st) return st;
  if (Status st = cs.Add("truth.roll", rl, 1e-5); !st) return st;
  for (int k = 0; k < 3; ++k) {
    std::vector<double> g, a;
    for (size_t i = 0; i < tr.t_s.size(); ++i) g.push_back(tr.gyro_drift_deg_per_h[i][k]), a.push_back(tr.accel_bias_ug[i][k]);
    if (Status st = cs.Add(std::string("truth.gyro_") + kAxisName[k], g, 1e-5); !st) return st;
    if (Status st = cs.Add(std::string("truth.accel_") + kAxisName[k], a, 1e-3); !st) return st;
  }
  return {};
}

Status AddNavColumns(const ReplayRun& r, ColumnStore& cs) {
  if (cs.Has("nav.t")) return {};
  SINSID_COL(t, r.nav, "time_s");
  SINSID_COL(lat, r.nav, "lat_deg");
  SINSID_COL(lon, r.nav, "lon_deg");
  const LocalEn en(r.lat0_rad, r.lon0_rad, r.h0_m);
  std::vector<double> e_aid, n_aid, e_out, n_out;
  for (size_t i = 0; i < t.size(); ++i) {
    const double e = en.E(lon[i] * kDegToRad), n = en.N(lat[i] * kDegToRad);
    const bool out = InOutage(r, t[i]);
    // Keep the boundary point in both so the two pieces join.
    const bool out_prev = i > 0 && InOutage(r, t[i - 1]);
    e_aid.push_back(!out || !out_prev ? e : kNaN), n_aid.push_back(!out || !out_prev ? n : kNaN);
    e_out.push_back(out || out_prev ? e : kNaN), n_out.push_back(out || out_prev ? n : kNaN);
  }
  if (Status s = cs.Add("nav.t", t, 1e-4); !s) return s;
  if (Status s = cs.Add("nav.e_aided", e_aid, 1e-3); !s) return s;
  if (Status s = cs.Add("nav.n_aided", n_aid, 1e-3); !s) return s;
  if (Status s = cs.Add("nav.e_outage", e_out, 1e-3); !s) return s;
  if (Status s = cs.Add("nav.n_outage", n_out, 1e-3); !s) return s;
  const struct { const char* col; const char* name; double scale; } kCols[] = {
      {"ve_mps", "nav.ve", 1e-5}, {"vn_mps", "nav.vn", 1e-5}, {"vu_mps", "nav.vu", 1e-5},
      {"heading_deg", "nav.heading", 1e-5}, {"pitch_deg", "nav.pitch", 1e-6}, {"roll_deg", "nav.roll", 1e-6},
      {"h_m", "nav.h", 1e-4}};
  for (const auto& c : kCols) {
    SINSID_COL(v, r.nav, c.col);
    if (Status s = cs.Add(c.name, v, c.scale); !s) return s;
  }
  return {};
}

Status AddGnssColumns(const ReplayRun& r, ColumnStore& cs) {
  if (cs.Has("gnss.t") || !r.drive) return {};
  auto g = CompareGnss(r);
  if (!g) return g.error();
  std::vector<double> ds_aid, ds_out;
  for (size_t i = 0; i < g->t.size(); ++i) {
    ds_aid.push_back(g->withheld[i] ? kNaN : g->ds[i]);
    ds_out.push_back(g->withheld[i] ? g->ds[i] : kNaN);
  }
  if (Status s = cs.Add("gnss.t", g->t, 1e-6); !s) return s;
  if (Status s = cs.Add("gnss.e", g->e, 1e-3); !s) return s;
  if (Status s = cs.Add("gnss.n", g->n, 1e-3); !s) return s;
  if (Status s = cs.Add("gnss.ve", g->ve, 1e-4); !s) return s;
  if (Status s = cs.Add("gnss.vn", g->vn, 1e-4); !s) return s;
  if (Status s = cs.Add("gnss.ds_aided", ds_aid, 1e-3); !s) return s;
  if (Status s = cs.Add("gnss.ds_outage", ds_out, 1e-3); !s) return s;
  if (Status s = cs.Add("gnss.dve", g->dve, 1e-4); !s) return s;
  if (Status s = cs.Add("gnss.dvn", g->dvn, 1e-4); !s) return s;
  return {};
}

const char* kNeedsDrive = "needs the drive's GNSS fixes: run `sinsid report RUN_DIR --drive DRIVE.sdrv`";

// ---- Fig. 4: horizontal path -------------------------------------------------
Expected<FigureResult> PathFigure(const ReplayRun& r, ColumnStore& cs) {
  if (Status s = AddNavColumns(r, cs); !s) return s.error();
  if (Status s = AddGnssColumns(r, cs); !s) return s.error();
  if (Status s = AddTruthColumns(r, cs); !s) return s.error();
  json f = Figure("path", "Horizontal path: INS with GNSS fixes and outage segments", "Fig. 4", "north (m)",
                  "Local plane at the first navigation epoch. INS drawn red inside the programmed GNSS outages.");
  f["type"] = "xy";
  f["xlabel"] = "east (m)";
  f["equal_aspect"] = true;
  f["shade_outages"] = false;
  if (r.drive) f["series"].push_back(Series("GNSS fixes", "gnss.e", "gnss.n", kGnssColor, true));
  if (r.truth && !r.truth->empty()) f["series"].push_back(Series("truth", "truth.e", "truth.n", kTruthColor, false, true));
  f["series"].push_back(Series("INS, GNSS-aided", "nav.e_aided", "nav.n_aided", "#1f77b4"));
  f["series"].push_back(Series("INS, in outage", "nav.e_outage", "nav.n_outage", kOutageColor));
  if (!r.drive) f["note"] = std::string(f["note"]) + " GNSS fixes not shown: " + kNeedsDrive + ".";
  return Show(f);
}

// ---- Figs. 5-7: attitude -----------------------------------------------------
FigureDef AttitudeDef(const char* id, const char* title, const char* paper, const char* col, const char* unit) {
  return {id, "Navigation", title, [=](const ReplayRun& r, ColumnStore& cs) -> Expected<FigureResult> {
            if (Status s = AddNavColumns(r, cs); !s) return s.error();
            if (Status s = AddTruthColumns(r, cs); !s) return s.error();
            json f = Figure(id, title, paper, unit);
            f["series"].push_back(Series("INS", "nav.t", std::string("nav.") + col, "#1f77b4"));
            if (r.truth && !r.truth->empty()) {
              f["series"].push_back(Series("truth", "truth.t", std::string("truth.") + col, kTruthColor, false, true));
            }
            return Show(f);
          }};
}

// ---- Figs. 8-9: raw vs smoothed signals at the raw rate ---------------------
Status AddRawColumns(const ReplayRun& r, ColumnStore& cs) {
  if (cs.Has("raw.t")) return {};
  const io::Drive& d = *r.drive;
  sensor::PrimaryProcessingConfig pc = r.cfg.primary;
  // Display only: the recurrent smoother of PP §4 switched on (with the run's
  // constants) so that the smoothed signal exists even when the replay fed the
  // cleaned one to navigation; the robust filter and its faults are unchanged.
  pc.smoothing.enabled = true;
  auto pp = sensor::PrimaryProcessor::Create(pc, sensor::ImuStreamInfo::FromDrive(d), r.cfg.calibration);
  if (!pp) return pp.error();
  const auto& recs = d.imu.records;
  const bool has_t = !d.imu.temperature.empty(), has_st = !d.imu.status.empty();
  const size_t n = recs.size();
  constexpr size_t kProbe = 100000;  // samples used to choose the display resolution
  std::vector<std::array<double, 12>> head;
  std::vector<double> head_t;
  head.reserve(std::min(n, kProbe));
  std::vector<ColumnEncoder> enc;
  std::optional<ColumnEncoder> tenc;
  double t_last = -std::numeric_limits<double>::infinity();
  sensor::NavIncrement ni;
  auto emit = [&](double ts, const std::array<double, 12>& v) {
    tenc->Push(ts);
    for (int c = 0; c < 12; ++c) enc[static_cast<size_t>(c)].Push(v[static_cast<size_t>(c)]);
  };
  // Range of each channel in display units (one cheap pass) so that the
  // quantization step is never too fine for the range (2^29 steps).
  std::array<double, 6> lo{}, hi{};
  lo.fill(std::numeric_limits<double>::infinity());
  hi.fill(-std::numeric_limits<double>::infinity());
  const bool gyro_inc = d.imu.gyro_signal == io::GyroSignal::kAngleIncrement_rad;
  const bool accel_inc = d.imu.accel_signal == io::AccelSignal::kVelocityIncrement_mps;
  for (size_t i = 1; i < n; ++i) {
    const double dt = NsToS(recs[i].t_ns - recs[i - 1].t_ns);
    if (!(dt > 0)) continue;
    for (int c = 0; c < 6; ++c) {
      const double y = c < 3 ? recs[i].gyro[c] * (gyro_inc ? 1.0 / dt : 1.0) * kRadToDeg
                             : recs[i].accel[c - 3] * (accel_inc ? 1.0 / dt : 1.0);
      if (std::isfinite(y)) lo[static_cast<size_t>(c)] = std::min(lo[static_cast<size_t>(c)], y), hi[static_cast<size_t>(c)] = std::max(hi[static_cast<size_t>(c)], y);
    }
  }
  auto start_encoders = [&]() {
    std::array<double, 6> res{};
    for (int c = 0; c < 6; ++c) {
      std::vector<double> x;
      x.reserve(head.size());
      for (const auto& h : head) x.push_back(h[static_cast<size_t>(c)]);
      // Floors: 1e-7 deg/s, 1e-7 m/s^2 (far below any tactical-grade noise).
      const auto cu = static_cast<size_t>(c);
      res[cu] = NoiseResolution(x, 1e-7);
      if (hi[cu] > lo[cu]) res[cu] = std::max(res[cu], (hi[cu] - lo[cu]) / 536870912.0);
    }
    tenc.emplace(1e-6, n);  // microseconds
    for (int c = 0; c < 12; ++c) enc.emplace_back(res[static_cast<size_t>(c % 6)], n);
    for (size_t i = 0; i < head.size(); ++i) emit(head_t[i], head[i]);
    head.clear();
    head.shrink_to_fit();
  };
  for (size_t i = 0; i < n; ++i) {
    pp->Push(recs[i], has_t ? &d.imu.temperature[i] : nullptr, has_st ? d.imu.status[i] : uint16_t{0}, &ni);
    if (i == 0) continue;  // the first record only initializes
    const auto& dg = pp->last_sample();
    const double ts = NsToS(dg.t_ns);
    if (!(ts > t_last)) continue;  // time-order faults: keep the axis ascending
    t_last = ts;
    std::array<double, 12> v{};
    for (int c = 0; c < 6; ++c) {
      const double k = c < 3 ? kRadToDeg : 1.0;  // gyro in deg/s
      v[static_cast<size_t>(c)] = dg.raw[static_cast<size_t>(c)] * k;
      v[static_cast<size_t>(c + 6)] = dg.smoothed[static_cast<size_t>(c)] * k;
    }
    if (tenc) {
      emit(ts, v);
    } else {
      head.push_back(v);
      head_t.push_back(ts);
      if (head.size() == kProbe) start_encoders();
    }
  }
  if (!tenc) start_encoders();
  auto tj = tenc->Finish();
  if (!tj) return Error{tj.error().code, "report", 0, "raw.t", tj.error().message};
  if (Status s = cs.AddEncoded("raw.t", *tj); !s) return s;
  for (int c = 0; c < 12; ++c) {
    const std::string name = std::string(c < 6 ? "raw." : "smooth.") + sensor::ChannelName(c % 6);
    auto j = enc[static_cast<size_t>(c)].Finish();
    if (!j) return Error{j.error().code, "report", 0, name, j.error().message};
    if (Status s = cs.AddEncoded(name, *j); !s) return s;
  }
  return {};
}

const char* kFaultColor[sensor::kNumFaultTypes] = {"#d62728", "#9467bd", "#8c564b", "#e377c2",
                                                   "#ff7f0e", "#17becf", "#7f7f7f"};

FigureDef RawDef(int channel) {
  const bool gyro = channel < 3;
  static std::string ids[6], titles[6];
  ids[channel] = std::string("raw_") + sensor::ChannelName(channel);
  titles[channel] = std::string(gyro ? "Gyro " : "Accelerometer ") + kAxisName[channel % 3] +
                    ": raw vs smoothed signal, detected faults marked";
  return {ids[channel].c_str(), "Primary processing (raw rate)", titles[channel].c_str(),
          [channel, gyro](const ReplayRun& r, ColumnStore& cs) -> Expected<FigureResult> {
            if (!r.drive) return Omit("needs the raw IMU samples: run `sinsid report RUN_DIR --drive DRIVE.sdrv`");
            if (!r.raw_signals) return Omit("raw signals switched off (--no-raw)");
            if (Status s = AddRawColumns(r, cs); !s) return s.error();
            const std::string ch = sensor::ChannelName(channel);
            json f = Figure("raw_" + ch, std::string(gyro ? "Gyro " : "Accelerometer ") + kAxisName[channel % 3] +
                                             ": raw vs smoothed signal, detected faults marked",
                            gyro ? "Fig. 8" : "Fig. 9", gyro ? "angular rate (deg/s)" : "specific force (m/s^2)",
                            "Sensor axes, before calibration, rate units (increments / dt). Smoothed: the recurrent "
                            "smoother of primary processing (docs/primary-processing.md §4) with the run's constants. "
                            "Ticks at the bottom: faults in faults.csv, coloured by type.");
            f["shade_outages"] = false;
            f["series"].push_back(Series("raw", "raw.t", "raw." + ch, "#9ecae1"));
            f["series"].push_back(Series("smoothed", "raw.t", "smooth." + ch, "#08306b"));
            // Fault marks by type (faults.csv: channel, type columns).
            auto tcol = r.faults.Find("time_s"), ccol = r.faults.Find("channel"), ycol = r.faults.Find("type");
            if (!tcol) return tcol.error();
            if (!ccol) return ccol.error();
            if (!ycol) return ycol.error();
            std::vector<std::vector<double>> by_type(sensor::kNumFaultTypes);
            for (size_t i = 0; i < r.faults.rows(); ++i) {
              const double c = r.faults.num[*ccol][i], y = r.faults.num[*ycol][i];
              if (!(c == channel || c == sensor::kImuChannel)) continue;
              if (y >= 0 && y < sensor::kNumFaultTypes) by_type[static_cast<size_t>(y)].push_back(r.faults.num[*tcol][i]);
            }
            f["marks"] = json::array();
            for (int k = 0; k < sensor::kNumFaultTypes; ++k) {
              if (by_type[static_cast<size_t>(k)].empty()) continue;
              const std::string name = "faults." + ch + "." + std::to_string(k);
              if (Status s = cs.Add(name, by_type[static_cast<size_t>(k)], 1e-6); !s) return s.error();
              f["marks"].push_back({{"t", name},
                                    {"label", sensor::FaultTypeName(static_cast<sensor::FaultType>(k))},
                                    {"color", kFaultColor[k]}});
            }
            return Show(f);
          }};
}

// ---- Figs. 10-13: sensor-error estimates with +-sigma -------------------------
FigureDef EstimateDef(bool gyro, int axis) {
  static std::string ids[6], titles[6];
  const int slot = (gyro ? 0 : 3) + axis;
  ids[slot] = std::string(gyro ? "gyro_drift_" : "accel_bias_") + kAxisName[axis];
  titles[slot] = std::string(gyro ? "Estimated gyro drift, axis " : "Estimated accelerometer bias, axis ") + kAxisName[axis] +
                 " (sensor frame), with +-1 sigma";
  return {ids[slot].c_str(), "Sensor-error estimates", titles[slot].c_str(),
          [gyro, axis, slot](const ReplayRun& r, ColumnStore& cs) -> Expected<FigureResult> {
            const std::string ax = kAxisName[axis];
            const std::string col = gyro ? "gyro_drift_" + ax + "_deg_per_h" : "accel_bias_" + ax + "_ug";
            const std::string scol = gyro ? "gyro_drift_sigma_" + ax + "_deg_per_h" : "accel_bias_sigma_" + ax + "_ug";
            SINSID_COL(t, r.est, "time_s");
            SINSID_COL(v, r.est, col);
            SINSID_COL(s, r.est, scol);
            if (Status st = AddTruthColumns(r, cs); !st) return st.error();
            std::vector<double> hi(v.size()), lo(v.size());
            for (size_t i = 0; i < v.size(); ++i) hi[i] = v[i] + s[i], lo[i] = v[i] - s[i];
            const double res = gyro ? 1e-5 : 1e-3;
            const std::string base = std::string("est.") + ids[slot];
            if (Status st = cs.Add("est.t", t, 1e-4); !st) return st.error();
            if (Status st = cs.Add(base, v, res); !st) return st.error();
            if (Status st = cs.Add(base + ".hi", hi, res); !st) return st.error();
            if (Status st = cs.Add(base + ".lo", lo, res); !st) return st.error();
            json f = Figure(ids[slot], titles[slot], gyro ? "Figs. 10-11" : "Figs. 12-13", gyro ? "drift (deg/h)" : "bias (ug)",
                            "Kalman estimate at each GNSS epoch (sensor_estimates.csv); band: +-1 sigma of P.");
            const char* color = kAxisColor[axis];
            f["series"].push_back(Series("estimate", "est.t", base, color));
            f["series"].push_back(Series("+1 sigma", "est.t", base + ".hi", color, false, true));
            f["series"].push_back(Series("-1 sigma", "est.t", base + ".lo", color, false, true));
            f["bands"] = json::array({{{"hi", 1}, {"lo", 2}}});
            if (r.truth && !r.truth->empty()) {
              f["series"].push_back(Series("truth (turn-on + Gauss-Markov)", "truth.t",
                                           std::string(gyro ? "truth.gyro_" : "truth.accel_") + ax, kTruthColor, false, true));
            }
            return Show(f);
          }};
}

// ---- Figs. 14-15, 17-18: velocities --------------------------------------------
FigureDef VelocityDef(const char* id, const char* title, const char* paper, const char* comp) {
  return {id, "Velocity", title, [=](const ReplayRun& r, ColumnStore& cs) -> Expected<FigureResult> {
            if (Status s = AddNavColumns(r, cs); !s) return s.error();
            if (Status s = AddGnssColumns(r, cs); !s) return s.error();
            if (Status s = AddTruthColumns(r, cs); !s) return s.error();
            json f = Figure(id, title, paper, std::string(comp) + " (m/s)");
            if (r.drive) f["series"].push_back(Series("GNSS", "gnss.t", std::string("gnss.") + (comp[2] == 'E' ? "ve" : "vn"), kGnssColor, true));
            f["series"].push_back(Series("INS", "nav.t", std::string("nav.") + (comp[2] == 'E' ? "ve" : "vn"), "#1f77b4"));
            if (r.truth && !r.truth->empty()) {
              f["series"].push_back(Series("truth", "truth.t", std::string("truth.") + (comp[2] == 'E' ? "ve" : "vn"), kTruthColor, false, true));
            }
            if (!r.drive) f["note"] = std::string("GNSS velocities not shown: ") + kNeedsDrive + ".";
            return Show(f);
          }};
}
Expected<FigureResult> VelocityErrorFigure(const ReplayRun& r, ColumnStore& cs) {
  if (!r.drive) return Omit(kNeedsDrive);
  if (Status s = AddGnssColumns(r, cs); !s) return s.error();
  json f = Figure("velocity_error", "Velocity error INS - GNSS at the GNSS epochs: V_E, V_N", "Figs. 17-18", "INS - GNSS (m/s)",
                  "INS interpolated from nav.csv to each GNSS epoch; inside outages this is the free-inertial error.");
  f["series"].push_back(Series("dV_E", "gnss.t", "gnss.dve", kAxisColor[0]));
  f["series"].push_back(Series("dV_N", "gnss.t", "gnss.dvn", kAxisColor[1]));
  return Show(f);
}

// ---- Fig. 16: GNSS availability ------------------------------------------------
Expected<FigureResult> AvailabilityFigure(const ReplayRun& r, ColumnStore& cs) {
  // Status per GNSS epoch: 0 no fix, 1 recorded (not offered: alignment),
  // 2 withheld (programmed outage), 3 rejected by the chi-square gate, 4 used.
  auto tcol = r.innov.Find("time_s"), kcol = r.innov.Find("kind"), ocol = r.innov.Find("outcome");
  if (!tcol) return tcol.error();
  if (!kcol) return kcol.error();
  if (!ocol) return ocol.error();
  std::map<long long, int> used;  // ms -> status, from the position updates
  for (size_t i = 0; i < r.innov.rows(); ++i) {
    if (r.innov.text[*kcol][i] != "position") continue;
    const std::string& o = r.innov.text[*ocol][i];
    used[std::llround(r.innov.num[*tcol][i] * 1000.0)] = o == "rejected" ? 3 : 4;
  }
  std::vector<double> t, v;
  if (r.drive) {
    const auto& g = r.drive->gnss;
    const double rate = r.drive->meta.gnss_rate_hz > 0 ? r.drive->meta.gnss_rate_hz : 1.0;
    for (size_t i = 0; i < g.size(); ++i) {
      const double ts = NsToS(g[i].t_ns);
      if (i > 0 && ts - NsToS(g[i - 1].t_ns) > 1.5 / rate) {  // recording gap: no fix
        t.push_back(NsToS(g[i - 1].t_ns) + 1.0 / rate), v.push_back(0);
      }
      int st = 1;
      if (InOutage(r, ts)) st = 2;
      // Match the update log by time (innovations.csv keeps ms).
      for (long long d = -1; d <= 1 && st == 1; ++d) {
        auto it = used.find(std::llround(ts * 1000.0) + d);
        if (it != used.end()) st = it->second;
      }
      t.push_back(ts), v.push_back(st);
    }
  } else {
    for (const auto& [ms, st] : used) t.push_back(static_cast<double>(ms) / 1000.0), v.push_back(st);
  }
  if (t.empty()) return Omit("no GNSS epochs in the drive and no position updates in innovations.csv");
  if (Status s = cs.Add("avail.t", t, 1e-6); !s) return s.error();
  if (Status s = cs.Add("avail.v", v, 1.0); !s) return s.error();
  json f = Figure("gnss_availability", "GNSS availability and use by the filter", "Fig. 16", "status",
                  r.drive ? "Per recorded GNSS epoch; 0 marks a recording gap."
                          : "From the position updates in innovations.csv only (no drive given: recorded epochs unknown).");
  json s = Series("status", "avail.t", "avail.v", "#1f77b4");
  s["step"] = true;
  f["series"].push_back(s);
  f["ycats"] = json::array({"no fix", "recorded, not offered", "withheld (outage)", "rejected", "used"});
  return Show(f);
}

// ---- Fig. 19: circular error dS -------------------------------------------------
Expected<FigureResult> DsTimeFigure(const ReplayRun& r, ColumnStore& cs) {
  if (!r.drive && !(r.truth && !r.truth->empty())) return Omit(kNeedsDrive);
  if (Status s = AddGnssColumns(r, cs); !s) return s.error();
  json f = Figure("ds_time", "Circular error dS over time", "Fig. 19", "dS (m)",
                  "dS of the paper (section 3): R = a(1 - 0.5 e^2 sin^2 phi), Krasovsky; INS at the antenna vs GNSS.");
  if (r.drive) {
    f["series"].push_back(Series("vs GNSS, aided", "gnss.t", "gnss.ds_aided", "#1f77b4", true));
    f["series"].push_back(Series("vs GNSS, in outage", "gnss.t", "gnss.ds_outage", kOutageColor));
  }
  if (r.truth && !r.truth->empty()) {
    SINSID_COL(t, r.nav, "time_s");
    SINSID_COL(lat, r.nav, "lat_deg");
    SINSID_COL(lon, r.nav, "lon_deg");
    std::vector<double> tl, tn, ds;
    for (size_t i = 0; i < r.truth->t_s.size(); ++i) {
      tl.push_back(r.truth->position[i].lat_rad), tn.push_back(r.truth->position[i].lon_rad);
    }
    for (size_t i = 0; i < t.size(); ++i) {
      const double la = Interp(r.truth->t_s, tl, t[i]), lo = Interp(r.truth->t_s, tn, t[i]);
      ds.push_back(std::isfinite(la) ? earth::CircularErrorPaper_m(lat[i] * kDegToRad, lon[i] * kDegToRad, la, lo) : kNaN);
    }
    if (Status s = AddNavColumns(r, cs); !s) return s.error();
    if (Status s = cs.Add("nav.ds_truth", ds, 1e-3); !s) return s.error();
    f["series"].push_back(Series("vs truth (IMU)", "nav.t", "nav.ds_truth", kTruthColor, false, true));
  }
  return Show(f);
}
Expected<FigureResult> DsOutageFigure(const ReplayRun& r, ColumnStore& cs) {
  const auto& o = r.summary["outages"];
  if (!o.is_array() || o.empty()) return Omit("the run had no GNSS outages (summary.json outages is empty)");
  std::vector<double> idx, end, mx, tend, tmx;
  bool truth = true;
  for (size_t i = 0; i < o.size(); ++i) {
    idx.push_back(static_cast<double>(i + 1));
    end.push_back(o[i].value("end_circular_error_m", kNaN));
    mx.push_back(o[i].value("max_circular_error_m", kNaN));
    truth = truth && o[i].contains("truth_end_circular_error_m");
    tend.push_back(o[i].value("truth_end_circular_error_m", kNaN));
    tmx.push_back(o[i].value("truth_max_circular_error_m", kNaN));
  }
  if (Status s = cs.Add("outage.i", idx, 1.0); !s) return s.error();
  if (Status s = cs.Add("outage.end", end, 1e-3); !s) return s.error();
  if (Status s = cs.Add("outage.max", mx, 1e-3); !s) return s.error();
  json f = Figure("ds_outage", "Circular error dS per outage (end of outage and maximum)", "Fig. 19", "dS (m)",
                  "From summary.json; outage k starts at the time listed in the summary table.");
  f["type"] = "bars";
  f["xlabel"] = "outage";
  f["shade_outages"] = false;
  f["series"].push_back(Series("end, vs GNSS", "outage.i", "outage.end", "#1f77b4"));
  f["series"].push_back(Series("max, vs GNSS", "outage.i", "outage.max", "#9ecae1"));
  if (truth) {
    if (Status s = cs.Add("outage.tend", tend, 1e-3); !s) return s.error();
    if (Status s = cs.Add("outage.tmax", tmx, 1e-3); !s) return s.error();
    f["series"].push_back(Series("end, vs truth", "outage.i", "outage.tend", "#d62728"));
    f["series"].push_back(Series("max, vs truth", "outage.i", "outage.tmax", "#fcae91"));
  }
  return Show(f);
}

// ---- Normalized innovations with chi-square bounds ----------------------------------
FigureDef InnovationDef(bool position) {
  const char* id = position ? "innov_pos" : "innov_vel";
  const char* title = position ? "Normalized GNSS position innovations nu_i / sqrt(S_ii)"
                               : "Normalized GNSS velocity innovations nu_i / sqrt(S_ii)";
  return {id, "Innovations", title, [=](const ReplayRun& r, ColumnStore& cs) -> Expected<FigureResult> {
            SINSID_COL(t, r.innov, "time_s");
            auto kcol = r.innov.Find("kind");
            if (!kcol) return kcol.error();
            const char* comps[3] = {"z_e", "z_n", "z_u"};
            std::vector<double> tt;
            std::vector<std::vector<double>> z(3);
            for (size_t i = 0; i < t.size(); ++i) {
              if ((r.innov.text[*kcol][i] == "position") != position) continue;
              tt.push_back(t[i]);
              for (int k = 0; k < 3; ++k) {
                auto c = r.innov.Find(comps[k]);
                if (!c) return c.error();
                z[static_cast<size_t>(k)].push_back(r.innov.num[*c][i]);
              }
            }
            if (tt.empty()) return Omit(std::string("no ") + (position ? "position" : "velocity") + " updates in innovations.csv");
            const std::string p = position ? "innov.pos." : "innov.vel.";
            if (Status s = cs.Add(p + "t", tt, 1e-4); !s) return s.error();
            json f = Figure(id, title, "", "normalized innovation (-)",
                            "Each component should stay within +-3 (99.7 % of N(0,1)) when the filter is consistent.");
            for (int k = 0; k < 3; ++k) {
              if (Status s = cs.Add(p + comps[k], z[static_cast<size_t>(k)], 1e-4); !s) return s.error();
              f["series"].push_back(Series(std::string(comps[k]).replace(0, 1, "nu"), p + "t", p + comps[k], kAxisColor[k], true));
            }
            f["hlines"] = json::array({{{"y", 3}, {"label", "+3"}}, {{"y", -3}, {"label", "-3"}}});
            return Show(f);
          }};
}
Expected<FigureResult> D2Figure(const ReplayRun& r, ColumnStore& cs) {
  SINSID_COL(t, r.innov, "time_s");
  SINSID_COL(d2, r.innov, "d2");
  auto kcol = r.innov.Find("kind"), ocol = r.innov.Find("outcome");
  if (!kcol) return kcol.error();
  if (!ocol) return ocol.error();
  if (t.empty()) return Omit("innovations.csv has no rows");
  std::vector<double> pos(t.size(), kNaN), vel(t.size(), kNaN), rej(t.size(), kNaN);
  for (size_t i = 0; i < t.size(); ++i) {
    const double v = std::max(d2[i], 1e-6);  // log axis
    if (r.innov.text[*ocol][i] == "rejected") rej[i] = v;
    else if (r.innov.text[*kcol][i] == "position") pos[i] = v;
    else vel[i] = v;
  }
  if (Status s = cs.Add("d2.t", t, 1e-4); !s) return s.error();
  if (Status s = cs.Add("d2.pos", pos, 1e-4); !s) return s.error();
  if (Status s = cs.Add("d2.vel", vel, 1e-4); !s) return s.error();
  if (Status s = cs.Add("d2.rej", rej, 1e-4); !s) return s.error();
  json f = Figure("innov_d2", "Innovation test statistic d^2 = nu' S^-1 nu with chi-square(3) bounds", "", "d^2 (-)",
                  "Rejected updates in red. Bounds: chi-square with 3 degrees of freedom and the filter's gate.");
  f["ylog"] = true;
  f["series"].push_back(Series("position", "d2.t", "d2.pos", kAxisColor[0], true));
  f["series"].push_back(Series("velocity", "d2.t", "d2.vel", kAxisColor[1], true));
  f["series"].push_back(Series("rejected", "d2.t", "d2.rej", kOutageColor, true));
  // chi2(3) quantiles: 95 % 7.815, 99.9 % 16.27 (tables).
  json h = json::array({{{"y", 7.815}, {"label", "chi2(3) 95 %"}}, {{"y", 16.27}, {"label", "chi2(3) 99.9 %"}}});
  if (r.config.contains("filter") && r.config["filter"].contains("gnss") &&
      r.config["filter"]["gnss"].contains("chi2_threshold") && r.config["filter"]["gnss"]["chi2_threshold"].is_number()) {
    const double g = r.config["filter"]["gnss"]["chi2_threshold"].get<double>();
    if (g > 0) h.push_back({{"y", g}, {"label", "gate"}, {"color", kOutageColor}});
  }
  f["hlines"] = h;
  return Show(f);
}

}  // namespace

const std::vector<FigureDef>& ReplayFigures() {
  static const std::vector<FigureDef> defs = [] {
    std::vector<FigureDef> d;
    d.push_back({"path", "Navigation", "Horizontal path", PathFigure});
    d.push_back(AttitudeDef("heading", "Heading (true, clockwise from north)", "Fig. 5", "heading", "heading (deg)"));
    d.push_back(AttitudeDef("pitch", "Pitch (nose up positive)", "Fig. 6", "pitch", "pitch (deg)"));
    d.push_back(AttitudeDef("roll", "Roll (right wing down positive)", "Fig. 7", "roll", "roll (deg)"));
    for (int c = 0; c < 6; ++c) d.push_back(RawDef(c));
    for (int k = 0; k < 3; ++k) d.push_back(EstimateDef(true, k));
    for (int k = 0; k < 3; ++k) d.push_back(EstimateDef(false, k));
    d.push_back(VelocityDef("ve", "East velocity V_E: INS against GNSS", "Fig. 14", "V_E"));
    d.push_back(VelocityDef("vn", "North velocity V_N: INS against GNSS", "Fig. 15", "V_N"));
    d.push_back({"velocity_error", "Velocity", "Velocity error INS - GNSS", VelocityErrorFigure});
    d.push_back({"gnss_availability", "GNSS", "GNSS availability", AvailabilityFigure});
    d.push_back({"ds_time", "Circular error", "Circular error dS over time", DsTimeFigure});
    d.push_back({"ds_outage", "Circular error", "Circular error dS per outage", DsOutageFigure});
    d.push_back(InnovationDef(true));
    d.push_back(InnovationDef(false));
    d.push_back({"innov_d2", "Innovations", "Innovation test statistic", D2Figure});
    return d;
  }();
  return defs;
}

nlohmann::json ReplaySummaryTable(const ReplayRun& r, const std::string& tool_version) {
  const json& s = r.summary;
  json rows = json::array();
  char buf[512];
  auto add = [&](const std::string& k, const std::string& v) { rows.push_back({k, v}); };
  const json& dj = s.value("drive", json::object());
  add("Drive", dj.value("name", std::string("?")));
  add("Drive content SHA-256", dj.value("content_sha256", std::string("?")));
  const auto& nt = r.nav.num.empty() ? std::vector<double>{} : r.nav.num[0];
  if (r.drive && !r.drive->imu.records.empty()) {
    const auto& rec = r.drive->imu.records;
    std::snprintf(buf, sizeof buf, "%.1f s (IMU %.3f .. %.3f s); navigation output %.1f .. %.1f s",
                  NsToS(rec[rec.size() - 1].t_ns - rec[0].t_ns), NsToS(rec[0].t_ns), NsToS(rec[rec.size() - 1].t_ns),
                  nt.empty() ? 0.0 : nt.front(), nt.empty() ? 0.0 : nt.back());
    add("Duration", buf);
    std::snprintf(buf, sizeof buf, "IMU %lld records at %.6g Hz; GNSS %zu epochs at %.6g Hz",
                  static_cast<long long>(rec.size()), r.drive->meta.imu_rate_hz, r.drive->gnss.size(),
                  r.drive->meta.gnss_rate_hz);
    add("Rates", buf);
  } else {
    std::snprintf(buf, sizeof buf, "navigation output %.1f .. %.1f s (drive not given: IMU span unknown)",
                  nt.empty() ? 0.0 : nt.front(), nt.empty() ? 0.0 : nt.back());
    add("Duration", buf);
    std::snprintf(buf, sizeof buf, "IMU %lld records; GNSS %lld epochs", dj.value("imu_records", 0LL),
                  dj.value("gnss_epochs", 0LL));
    add("Records", buf);
  }
  const json& a = s.value("alignment", json::object());
  std::snprintf(buf, sizeof buf, "coarse heading %.3f, pitch %.4f, roll %.4f deg; fine heading %.3f, pitch %.4f, roll %.4f deg; navigation from %.1f s",
                a.value("coarse_heading_deg", 0.0), a.value("coarse_pitch_deg", 0.0), a.value("coarse_roll_deg", 0.0),
                a.value("heading_deg", 0.0), a.value("pitch_deg", 0.0), a.value("roll_deg", 0.0),
                a.value("navigation_start_s", 0.0));
  add("Alignment", buf);
  if (a.contains("truth_heading_error_arcmin")) {
    std::snprintf(buf, sizeof buf, "heading %.2f arcmin, pitch %.1f arcsec, roll %.1f arcsec",
                  a.value("truth_heading_error_arcmin", 0.0), a.value("truth_pitch_error_arcsec", 0.0),
                  a.value("truth_roll_error_arcsec", 0.0));
    add("Alignment error vs truth", buf);
  }
  const json& m = s.value("metrics", json::object());
  const json& o = s.value("outages", json::array());
  std::snprintf(buf, sizeof buf, "%zu outages; end-of-outage dS RMS %.2f m, max dS %.2f m (vs GNSS)", o.size(),
                m.value("outage_ds_rms_m", 0.0), m.value("outage_ds_max_m", 0.0));
  add("Outages", buf);
  if (m.contains("truth_outage_ds_rms_m")) {
    std::snprintf(buf, sizeof buf, "outage dS RMS %.2f m, max %.2f m; aided horizontal RMS %.2f m",
                  m.value("truth_outage_ds_rms_m", 0.0), m.value("truth_outage_ds_max_m", 0.0),
                  m.value("truth_horizontal_rms_m", 0.0));
    add("Errors vs truth", buf);
  }
  std::string starts;
  for (size_t i = 0; i < o.size(); ++i) {
    std::snprintf(buf, sizeof buf, "%s%zu: %.0f s + %.0f s", i ? "; " : "", i + 1, o[i].value("start_s", 0.0),
                  o[i].value("length_s", 0.0));
    starts += buf;
  }
  if (!starts.empty()) add("Outage windows", starts);
  std::snprintf(buf, sizeof buf, "position %.3f m, velocity %.4f m/s; innovation objective %.6g",
                m.value("rms_position_innovation_m", 0.0), m.value("rms_velocity_innovation_mps", 0.0),
                m.value("innovation_objective", 0.0));
  add("Innovation RMS", buf);
  const json& f = s.value("filter", json::object());
  std::snprintf(buf, sizeof buf,
                "%d states; updates accepted %lld, inflated %lld, rejected %lld (position %lld, velocity %lld); gate recoveries %lld, divergence resets %lld",
                f.value("states", 0), f.value("updates_accepted", 0LL), f.value("updates_inflated", 0LL),
                f.value("updates_rejected", 0LL), f.value("position_rejected", 0LL), f.value("velocity_rejected", 0LL),
                f.value("gate_recoveries", 0LL), f.value("divergence_resets", 0LL));
  add("Filter", buf);
  const json& fl = s.value("faults", json::object());
  std::snprintf(buf, sizeof buf, "%lld episodes detected, %lld logged", fl.value("episodes", 0LL), fl.value("logged", 0LL));
  add("Faults (primary processing)", buf);
  std::snprintf(buf, sizeof buf, "%.3f s", s.value("run", json::object()).value("wall_time_s", 0.0));
  add("Replay wall time", buf);
  add("Report tool", "sinsid " + tool_version);
  return rows;
}

}  // namespace sinsid::report::internal
