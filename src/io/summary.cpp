#include "sinsid/io/summary.hpp"

#include <openssl/evp.h>

#include <algorithm>

#include "sinsid/core/hash.hpp"
#include "sinsid/io/drive_file.hpp"

namespace sinsid::io {

DriveSummary Summarize(const Drive& d, const LoadOptions& opt) {
  DriveSummary s;
  s.imu_records = d.imu.records.size();
  s.gnss_epochs = d.gnss.size();
  std::vector<TimeNs> t(d.imu.records.size());
  for (size_t i = 0; i < t.size(); ++i) t[i] = d.imu.records[i].t_ns;
  s.imu_rate_hz = MedianRateHz(t);
  t.resize(d.gnss.size());
  for (size_t i = 0; i < t.size(); ++i) t[i] = d.gnss[i].t_ns;
  s.gnss_rate_hz = MedianRateHz(t);
  bool any = false;
  auto span = [&](TimeNs a, TimeNs b) {
    if (!any) {
      s.t_first_ns = a, s.t_last_ns = b, any = true;
    } else {
      s.t_first_ns = std::min(s.t_first_ns, a), s.t_last_ns = std::max(s.t_last_ns, b);
    }
  };
  if (!d.imu.records.empty()) span(d.imu.records.front().t_ns, d.imu.records.back().t_ns);
  if (!d.gnss.empty()) span(d.gnss.front().t_ns, d.gnss.back().t_ns);
  LoadReport rep;
  FindGaps(d, opt, &rep);
  s.imu_gaps = rep.imu_gaps;
  s.gnss_outages = rep.gnss_gaps;
  for (const auto& g : d.gnss) s.gnss_with_velocity += g.has_velocity ? 1 : 0;
  s.has_temperature = !d.imu.temperature.empty();
  s.has_status = !d.imu.status.empty();
  for (uint16_t st : d.imu.status) s.imu_status_flagged += st != 0 ? 1 : 0;
  return s;
}

nlohmann::json SummaryToJson(const Drive& d, const DriveSummary& s) {
  auto gaps = [](const std::vector<TimeGap>& v) {
    nlohmann::json a = nlohmann::json::array();
    for (const auto& g : v) {
      a.push_back({{"start_s", NsToS(g.t_before_ns)}, {"end_s", NsToS(g.t_after_ns)},
                   {"length_s", g.length_s()}, {"index_after", g.index_after}});
    }
    return a;
  };
  nlohmann::json j;
  j["imu"] = {{"records", s.imu_records},
              {"median_rate_hz", s.imu_rate_hz},
              {"gyro_signal", d.imu.gyro_signal == GyroSignal::kAngularRate_radps ? "angular_rate_radps" : "angle_increment_rad"},
              {"accel_signal", d.imu.accel_signal == AccelSignal::kSpecificForce_mps2 ? "specific_force_mps2" : "velocity_increment_mps"},
              {"has_temperature", s.has_temperature},
              {"has_status", s.has_status},
              {"status_flagged", s.imu_status_flagged},
              {"gaps", gaps(s.imu_gaps)}};
  j["gnss"] = {{"epochs", s.gnss_epochs},
               {"median_rate_hz", s.gnss_rate_hz},
               {"with_velocity", s.gnss_with_velocity},
               {"outages", gaps(s.gnss_outages)}};
  j["time_span"] = {{"first_s", NsToS(s.t_first_ns)}, {"last_s", NsToS(s.t_last_ns)},
                    {"duration_s", NsToS(s.t_last_ns - s.t_first_ns)}};
  j["meta"] = MetadataToJson(d.meta);
  return j;
}

std::string DriveContentSha256(const Drive& d) {
  return d.content_sha256.empty() ? ComputeDriveContentSha256(d) : d.content_sha256;
}

std::string ComputeDriveContentSha256(const Drive& d) { return ComputeDriveContentSha256(d, d.meta); }

Status VerifyContentSha256(const Drive& d, const std::string& where) {
  if (d.content_sha256.empty() || ComputeDriveContentSha256(d) == d.content_sha256) return {};
  return BadInput(where, 0, "content_sha256", "the digest in the header does not match the drive's samples and metadata");
}

std::string ComputeDriveContentSha256(const Drive& d, const DriveMetadata& m) {
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr);
  const std::string meta = MetadataToJson(m).dump();
  EVP_DigestUpdate(ctx, meta.data(), meta.size());
  const uint8_t sig[2] = {static_cast<uint8_t>(d.imu.gyro_signal), static_cast<uint8_t>(d.imu.accel_signal)};
  EVP_DigestUpdate(ctx, sig, 2);
  EVP_DigestUpdate(ctx, d.imu.records.data(), d.imu.records.size() * sizeof(ImuRecord));
  EVP_DigestUpdate(ctx, d.imu.temperature.data(), d.imu.temperature.size() * sizeof(ImuTemperature));
  EVP_DigestUpdate(ctx, d.imu.status.data(), d.imu.status.size() * sizeof(uint16_t));
  for (const auto& g : d.gnss) {
    const double v[] = {static_cast<double>(g.t_ns), g.lat_rad, g.lon_rad, g.h_m,
                        g.v_enu_mps.x(), g.v_enu_mps.y(), g.v_enu_mps.z(),
                        g.sigma_pos_enu_m.x(), g.sigma_pos_enu_m.y(), g.sigma_pos_enu_m.z(),
                        g.sigma_vel_enu_mps.x(), g.sigma_vel_enu_mps.y(), g.sigma_vel_enu_mps.z(),
                        static_cast<double>(g.fix), g.has_velocity ? 1.0 : 0.0, static_cast<double>(g.num_sats)};
    EVP_DigestUpdate(ctx, v, sizeof v);
  }
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned n = 0;
  EVP_DigestFinal_ex(ctx, md, &n);
  EVP_MD_CTX_free(ctx);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string s(2 * n, '0');
  for (unsigned i = 0; i < n; ++i) s[2 * i] = kHex[md[i] >> 4], s[2 * i + 1] = kHex[md[i] & 15];
  return s;
}

}  // namespace sinsid::io
