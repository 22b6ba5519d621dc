// gnss-ins-sim truth as a replay reference: time base equal to the imported
// drive's, frames (NED velocity and body-to-NED attitude -> ENU), and a
// GNSS-aided replay of the public drive that stays close to its truth.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "common/test_paths.hpp"
#include "sinsid/earth/earth.hpp"
#include "sinsid/io/importers.hpp"
#include "sinsid/replay/reference.hpp"
#include "sinsid/replay/replay.hpp"

namespace sinsid::replay {
namespace {

const char* kDir = "gnss-ins-sim-public";

std::string DataDir() { return (test::SharedDatasets() / kDir).string(); }

TEST(GnssInsSimTruth, TimeBaseAndFramesMatchTheImportedDrive) {
  SINSID_REQUIRE_DATASET(kDir);
  auto ref = LoadGnssInsSimTruth(DataDir());
  ASSERT_TRUE(ref.ok()) << ref.error().ToString();
  auto imp = io::ImportGnssInsSim(DataDir(), {});
  ASSERT_TRUE(imp.ok()) << imp.error().ToString();
  const auto& recs = imp->drive.imu.records;
  // One truth row per IMU record; record i is the increment over
  // [t_i, t_i+1] (stamped at its end), truth row i the state at t_i.
  ASSERT_EQ(ref->t_ns.size(), recs.size());
  ASSERT_EQ(ref->q_n_b.size(), recs.size());
  for (size_t i = 0; i + 1 < recs.size(); i += 97) ASSERT_EQ(ref->t_ns[i + 1], recs[i].t_ns) << i;
  EXPECT_EQ(ref->t_ns.back() + 10'000'000, recs.back().t_ns);

  // Velocity frame: the ENU velocity integrates to the position change
  // (trapezoid at 100 Hz; E from dlon, N from dlat, U from dh).
  double max_err_m = 0.0, path_m = 0.0;
  Vec3 d_int = Vec3::Zero();
  const size_t n = ref->t_ns.size();
  const auto& p0 = ref->position.front();
  for (size_t i = 1; i < n; ++i) {
    const double dt = NsToS(ref->t_ns[i] - ref->t_ns[i - 1]);
    d_int += 0.5 * dt * (ref->v_enu_mps[i] + ref->v_enu_mps[i - 1]);
    path_m += 0.5 * dt * (ref->v_enu_mps[i] + ref->v_enu_mps[i - 1]).head<2>().norm();
    if (i % 100 != 0) continue;
    const auto& p = ref->position[i];
    const auto radii = earth::RadiiOfCurvature(earth::Ellipsoid::Wgs84(), p0.lat_rad);
    const Vec3 d_pos((p.lon_rad - p0.lon_rad) * (radii.R_prime_vertical_m + p0.h_m) * std::cos(p0.lat_rad),
                     (p.lat_rad - p0.lat_rad) * (radii.R_meridian_m + p0.h_m), p.h_m - p0.h_m);
    max_err_m = std::max(max_err_m, (d_pos - d_int).norm());
  }
  ASSERT_GT(path_m, 200.0);  // the drive moves: the frame check is not vacuous
  // Flat-earth approximation over < 1 km: errors of order 1e-4 of the distance.
  EXPECT_LT(max_err_m, 0.5) << "path " << path_m << " m";

  // Attitude: the body moves along its forward axis (a car), which pins
  // body-to-NED (not NED-to-body) and the heading sense; the Euler file is
  // compared in EulerFileGivesTheSameAttitude.
  double max_fwd_angle = 0.0;
  for (size_t i = 0; i < n; i += 50) {
    const Vec3 v = ref->v_enu_mps[i];
    if (v.head<2>().norm() < 0.5) continue;
    const Vec3 fwd_n = ref->q_n_b[i] * Vec3::UnitX();
    max_fwd_angle = std::max(max_fwd_angle, std::acos(std::clamp(fwd_n.dot(v) / v.norm(), -1.0, 1.0)));
  }
  EXPECT_LT(max_fwd_angle, 2.0 * kDegToRad);
}

TEST(GnssInsSimTruth, EulerFileGivesTheSameAttitude) {
  SINSID_REQUIRE_DATASET(kDir);
  // A copy of the folder without the quaternion file: the reader falls back to the Euler angles.
  const auto dir = test::ScratchDir("gnss_ins_sim_euler");
  std::filesystem::create_directories(dir / "truth");
  for (const char* f : {"time.csv"}) std::filesystem::copy_file(test::SharedDatasets() / kDir / f, dir / f);
  for (const char* f : {"ref_pos.csv.gz", "ref_vel.csv.gz", "ref_att_euler.csv.gz"})
    std::filesystem::copy_file(test::SharedDatasets() / kDir / "truth" / f, dir / "truth" / f);
  auto e = LoadGnssInsSimTruth(dir.string());
  ASSERT_TRUE(e.ok()) << e.error().ToString();
  auto q = LoadGnssInsSimTruth(DataDir());
  ASSERT_TRUE(q.ok());
  ASSERT_EQ(e->q_n_b.size(), q->q_n_b.size());
  double max_rad = 0.0;
  for (size_t i = 0; i < q->q_n_b.size(); i += 7) max_rad = std::max(max_rad, q->q_n_b[i].angularDistance(e->q_n_b[i]));
  EXPECT_LT(max_rad, 1e-9);  // the Euler file is written with 19 digits
}

TEST(GnssInsSimTruth, ErrorsNameFileLineAndColumn) {
  const auto dir = test::ScratchDir("gnss_ins_sim_bad_truth");
  std::filesystem::create_directories(dir / "truth");
  std::ofstream(dir / "time.csv") << "time (sec)\n0\n0.01\n0.02\n";
  std::ofstream(dir / "truth" / "ref_pos.csv") << "ref_pos_lat (deg),ref_pos_lon (deg),ref_pos_alt (m)\n"
                                                  "55,37,150\n55,x,150\n55,37,150\n";
  std::ofstream(dir / "truth" / "ref_vel.csv") << "ref_vel_x (m/s),ref_vel_y (m/s),ref_vel_z (m/s)\n0,0,0\n0,0,0\n0,0,0\n";
  auto r = LoadGnssInsSimTruth(dir.string());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().line, 3);
  EXPECT_EQ(r.error().field, "ref_pos_lon");
  EXPECT_NE(r.error().file.find("ref_pos.csv"), std::string::npos);
  // Wrong unit in a header.
  std::ofstream(dir / "truth" / "ref_pos.csv") << "ref_pos_lat (deg),ref_pos_lon (deg),ref_pos_alt (km)\n55,37,150\n55,37,150\n55,37,150\n";
  r = LoadGnssInsSimTruth(dir.string());
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().line, 1);
  EXPECT_NE(r.error().message.find("unit"), std::string::npos) << r.error().ToString();
  // Row count differs from time.csv.
  std::ofstream(dir / "truth" / "ref_pos.csv") << "ref_pos_lat (deg),ref_pos_lon (deg),ref_pos_alt (m)\n55,37,150\n55,37,150\n";
  r = LoadGnssInsSimTruth(dir.string());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("time.csv has 3"), std::string::npos) << r.error().ToString();
  // No folder.
  EXPECT_FALSE(LoadGnssInsSimTruth((dir / "nope").string()).ok());
}

TEST(GnssInsSimTruth, AidedReplayStaysNearTruth) {
  SINSID_REQUIRE_DATASET(kDir);
  auto ref = LoadGnssInsSimTruth(DataDir());
  ASSERT_TRUE(ref.ok()) << ref.error().ToString();
  auto imp = io::ImportGnssInsSim(DataDir(), {});
  ASSERT_TRUE(imp.ok()) << imp.error().ToString();
  ReplayConfig c;
  c.nav_output_rate_hz = 10.0;
  auto r = Replay(imp->drive, c, &*ref);
  ASSERT_TRUE(r.ok()) << r.error().ToString();
  // GNSS 1 m / 2 m (E, N / U) 1-sigma at 1 Hz, one 30 s outage from the drive's
  // visibility flags: the aided horizontal error stays at the GNSS noise level.
  std::cout << "gnss-ins-sim aided: horizontal RMS vs truth " << r->truth_horizontal_rms_m << " m, "
            << r->nav_epochs << " epochs\n";
  EXPECT_GE(r->truth_horizontal_rms_m, 0.0);
  EXPECT_LT(r->truth_horizontal_rms_m, 1.5);
  // The same without the reference is the same navigation solution.
  auto r0 = Replay(imp->drive, c, nullptr);
  ASSERT_TRUE(r0.ok());
  ASSERT_EQ(r0->nav.size(), r->nav.size());
  EXPECT_EQ(r0->nav.back().lat_deg, r->nav.back().lat_deg);
}

}  // namespace
}  // namespace sinsid::replay
