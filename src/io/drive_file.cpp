// Binary drive format, see include/sinsid/io/drive_file.hpp.
#include "sinsid/io/drive_file.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>
#include <thread>
#include <type_traits>

#include "sinsid/io/summary.hpp"

namespace sinsid::io {
namespace {

static_assert(std::endian::native == std::endian::little, "the .sdrv format is little-endian");
static_assert(std::is_trivially_copyable_v<ImuRecord> && std::is_trivially_copyable_v<ImuTemperature>);

constexpr char kMagic[8] = {'S', 'I', 'N', 'S', 'I', 'D', 'R', 'V'};
constexpr uint64_t kMaxHeaderBytes = 64ull << 20;

/// GnssEpoch on disk: fixed layout independent of Eigen's.
struct GnssDiskRecord {
  int64_t t_ns;
  double lat_rad, lon_rad, h_m;
  double v_enu_mps[3];
  double sigma_pos_enu_m[3];
  double sigma_vel_enu_mps[3];
  uint8_t fix;
  uint8_t has_velocity;
  uint8_t num_sats;
  uint8_t pad[5];
};
static_assert(sizeof(GnssDiskRecord) == 112);

GnssDiskRecord ToDisk(const GnssEpoch& g) {
  GnssDiskRecord d{};
  d.t_ns = g.t_ns;
  d.lat_rad = g.lat_rad;
  d.lon_rad = g.lon_rad;
  d.h_m = g.h_m;
  for (int k = 0; k < 3; ++k) {
    d.v_enu_mps[k] = g.v_enu_mps[k];
    d.sigma_pos_enu_m[k] = g.sigma_pos_enu_m[k];
    d.sigma_vel_enu_mps[k] = g.sigma_vel_enu_mps[k];
  }
  d.fix = static_cast<uint8_t>(g.fix);
  d.has_velocity = g.has_velocity ? 1 : 0;
  d.num_sats = g.num_sats;
  return d;
}

GnssEpoch FromDisk(const GnssDiskRecord& d) {
  GnssEpoch g;
  g.t_ns = d.t_ns;
  g.lat_rad = d.lat_rad;
  g.lon_rad = d.lon_rad;
  g.h_m = d.h_m;
  for (int k = 0; k < 3; ++k) {
    g.v_enu_mps[k] = d.v_enu_mps[k];
    g.sigma_pos_enu_m[k] = d.sigma_pos_enu_m[k];
    g.sigma_vel_enu_mps[k] = d.sigma_vel_enu_mps[k];
  }
  g.fix = static_cast<GnssFix>(d.fix);
  g.has_velocity = d.has_velocity != 0;
  g.num_sats = d.num_sats;
  return g;
}

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using FilePtr = std::unique_ptr<std::FILE, FileCloser>;

const char* GyroName(GyroSignal s) { return s == GyroSignal::kAngularRate_radps ? "angular_rate_radps" : "angle_increment_rad"; }
const char* AccelName(AccelSignal s) {
  return s == AccelSignal::kSpecificForce_mps2 ? "specific_force_mps2" : "velocity_increment_mps";
}

class Writer {
 public:
  explicit Writer(std::FILE* f) : f_(f) {}
  bool Raw(const void* p, size_t n) { return n == 0 || std::fwrite(p, 1, n, f_) == n; }
  template <class T>
  bool Pod(const T& v) { return Raw(&v, sizeof(T)); }
  bool Section(const char tag[8], uint64_t count, const void* data, uint64_t bytes, XXH3_state_t* trailer) {
    const uint64_t h = XXH3_64bits(data, bytes);
    XXH3_64bits_update(trailer, &h, sizeof h);
    static constexpr char kZeros[8] = {};
    return Raw(tag, 8) && Pod(count) && Pod(bytes) && Raw(data, bytes) && Raw(kZeros, (8 - bytes % 8) % 8) && Pod(h);
  }

 private:
  std::FILE* f_;
};

/// Read-only view of the whole file, mapped populated (one bulk fault-in;
/// see core/bulk_allocator.hpp for why page faults matter here).
class MappedFile final : public MappedRegion {
 public:
  explicit MappedFile(const std::string& path) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) return;
    struct stat st {};
    if (::fstat(fd_, &st) != 0) return;
    size_ = static_cast<size_t>(st.st_size);
    if (size_ == 0) {
      ok_ = true;
      return;
    }
    // Populate read-only (no copy-on-write copies up front), then allow
    // writes: a written page is copied privately on first write.
    void* p = ::mmap(nullptr, size_, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd_, 0);
    if (p == MAP_FAILED) return;
    if (::mprotect(p, size_, PROT_READ | PROT_WRITE) != 0) {
      ::munmap(p, size_);
      return;
    }
    data_ = static_cast<const char*>(p);
    ok_ = true;
  }
  ~MappedFile() override {
    if (data_ != nullptr) ::munmap(const_cast<char*>(data_), size_);
    if (fd_ >= 0) ::close(fd_);
  }
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  [[nodiscard]] bool ok() const { return ok_; }
  [[nodiscard]] const char* data() const { return data_; }
  [[nodiscard]] size_t size() const { return size_; }

 private:
  int fd_ = -1;
  const char* data_ = nullptr;
  size_t size_ = 0;
  bool ok_ = false;
};

/// Bounds-checked cursor over the mapped bytes.
class Reader {
 public:
  Reader(const MappedFile& m, std::string path) : p_(m.data()), n_(m.size()), path_(std::move(path)) {}
  Status Raw(void* dst, size_t n, const std::string& what) {
    const char* src = nullptr;
    if (Status s = Span(&src, n, what); !s) return s;
    if (n != 0) std::memcpy(dst, src, n);
    return {};
  }
  /// Points *src at the next n bytes without copying.
  Status Span(const char** src, size_t n, const std::string& what) {
    if (n > n_ - pos_) return BadInput(path_, 0, what, "file is truncated (unexpected end of file)");
    *src = p_ + pos_;
    pos_ += n;
    return {};
  }
  template <class T>
  Status Pod(T* v, const std::string& what) { return Raw(v, sizeof(T), what); }
  [[nodiscard]] size_t remaining() const { return n_ - pos_; }

 private:
  const char* p_;
  size_t n_;
  size_t pos_ = 0;
  std::string path_;
};

}  // namespace

nlohmann::json MetadataToJson(const DriveMetadata& m) {
  nlohmann::json j;
  j["name"] = m.name;
  j["time_base"] = m.time_base;
  j["q_b_s_wxyz"] = {m.q_b_s.w(), m.q_b_s.x(), m.q_b_s.y(), m.q_b_s.z()};
  j["lever_arm_b_m"] = {m.lever_arm_b_m.x(), m.lever_arm_b_m.y(), m.lever_arm_b_m.z()};
  j["imu_rate_hz"] = m.imu_rate_hz;
  j["gnss_rate_hz"] = m.gnss_rate_hz;
  j["timing"] = {{"present", m.timing.present},
                 {"coarse_align_start_ns", m.timing.coarse_align_start_ns},
                 {"fine_align_start_ns", m.timing.fine_align_start_ns},
                 {"navigation_start_ns", m.timing.navigation_start_ns}};
  if (m.initial_alignment_position) {
    j["initial_alignment_position"] = {{"lat_deg", m.initial_alignment_position->lat_rad * kRadToDeg},
                                       {"lon_deg", m.initial_alignment_position->lon_rad * kRadToDeg},
                                       {"h_m", m.initial_alignment_position->h_m}};
  }
  nlohmann::json src = nlohmann::json::array();
  for (const auto& s : m.sources) src.push_back({{"path", s.path}, {"sha256", s.sha256}, {"role", s.role}});
  j["sources"] = src;
  j["importer"] = m.importer;
  if (!m.imu_preset.empty()) j["imu_preset"] = m.imu_preset;  // absent in older files
  return j;
}

Expected<DriveMetadata> MetadataFromJson(const nlohmann::json& j, const std::string& where) {
  DriveMetadata m;
  try {
    m.name = j.at("name").get<std::string>();
    m.time_base = j.at("time_base").get<std::string>();
    const auto q = j.at("q_b_s_wxyz").get<std::vector<double>>();
    if (q.size() != 4) return BadInput(where, 0, "meta.q_b_s_wxyz", "expected 4 numbers");
    m.q_b_s = Quat(q[0], q[1], q[2], q[3]);
    const auto l = j.at("lever_arm_b_m").get<std::vector<double>>();
    if (l.size() != 3) return BadInput(where, 0, "meta.lever_arm_b_m", "expected 3 numbers");
    m.lever_arm_b_m = Vec3(l[0], l[1], l[2]);
    m.imu_rate_hz = j.at("imu_rate_hz").get<double>();
    m.gnss_rate_hz = j.at("gnss_rate_hz").get<double>();
    const auto& t = j.at("timing");
    m.timing.present = t.at("present").get<bool>();
    m.timing.coarse_align_start_ns = t.at("coarse_align_start_ns").get<int64_t>();
    m.timing.fine_align_start_ns = t.at("fine_align_start_ns").get<int64_t>();
    m.timing.navigation_start_ns = t.at("navigation_start_ns").get<int64_t>();
    if (j.contains("initial_alignment_position")) {
      const auto& p = j["initial_alignment_position"];
      m.initial_alignment_position = GeodeticPosition{p.at("lat_deg").get<double>() * kDegToRad,
                                                      p.at("lon_deg").get<double>() * kDegToRad,
                                                      p.at("h_m").get<double>()};
    }
    for (const auto& s : j.at("sources")) {
      m.sources.push_back({s.at("path").get<std::string>(), s.at("sha256").get<std::string>(),
                           s.at("role").get<std::string>()});
    }
    m.importer = j.at("importer").get<std::string>();
    if (j.contains("imu_preset")) m.imu_preset = j["imu_preset"].get<std::string>();
  } catch (const nlohmann::json::exception& e) {
    return BadInput(where, 0, "header", std::string("bad drive metadata: ") + e.what());
  }
  return m;
}

Status WriteDriveFile(const Drive& drive, const std::string& path, bool overwrite) {
  std::error_code ec;
  if (!overwrite && std::filesystem::exists(path, ec)) {
    return Error{ErrorCode::kBadUsage, path, 0, {}, "exists; refusing to overwrite (use --force)"};
  }
  if (Status s = ValidateDrive(drive, path, LoadOptions{}); !s) return s;
  // Write to a temporary file beside the target, then rename: a crash never
  // leaves a half-written drive under the final name.
  const std::string tmp = path + ".partial";
  {
    FilePtr f(std::fopen(tmp.c_str(), "wb"));
    if (!f) return IoError(tmp, "cannot open for writing");
    nlohmann::json h;
    h["format"] = "sinsid-drive";
    h["version"] = kDriveFileVersion;
    h["meta"] = MetadataToJson(drive.meta);
    h["gyro_signal"] = GyroName(drive.imu.gyro_signal);
    h["accel_signal"] = AccelName(drive.imu.accel_signal);
    // Stored so that a replay's summary does not hash the samples again
    // (Drive::content_sha256); readers of older files compute it. Always
    // computed here, over the metadata as the reader will get it back (the
    // header keeps latitude and longitude in degrees, which need not
    // round-trip to the same radians).
    auto meta_back = MetadataFromJson(h["meta"], path);
    h["content_sha256"] = ComputeDriveContentSha256(drive, meta_back ? *meta_back : drive.meta);
    std::string hs = h.dump();
    // Pad with spaces (valid JSON whitespace) so every section starts 8-byte aligned.
    hs.append((8 - (16 + hs.size()) % 8) % 8, ' ');
    std::vector<GnssDiskRecord> g(drive.gnss.size());
    for (size_t i = 0; i < g.size(); ++i) g[i] = ToDisk(drive.gnss[i]);

    XXH3_state_t* trailer = XXH3_createState();
    XXH3_64bits_reset(trailer);
    XXH3_64bits_update(trailer, hs.data(), hs.size());
    Writer w(f.get());
    const auto& imu = drive.imu;
    bool ok = w.Raw(kMagic, 8) && w.Pod(kDriveFileVersion) && w.Pod(static_cast<uint32_t>(hs.size())) &&
              w.Raw(hs.data(), hs.size()) &&
              w.Section("IMU_REC ", imu.records.size(), imu.records.data(), imu.records.size() * sizeof(ImuRecord), trailer) &&
              w.Section("IMU_TMP ", imu.temperature.size(), imu.temperature.data(),
                        imu.temperature.size() * sizeof(ImuTemperature), trailer) &&
              w.Section("IMU_STA ", imu.status.size(), imu.status.data(), imu.status.size() * sizeof(uint16_t), trailer) &&
              w.Section("GNSS_EP ", g.size(), g.data(), g.size() * sizeof(GnssDiskRecord), trailer);
    const uint64_t th = XXH3_64bits_digest(trailer);
    XXH3_freeState(trailer);
    ok = ok && w.Raw("END     ", 8) && w.Pod(th);
    if (!ok || std::fflush(f.get()) != 0) {
      f.reset();
      std::filesystem::remove(tmp, ec);
      return IoError(path, "write failed (disk full?)");
    }
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) return IoError(path, "cannot rename temporary file: " + ec.message());
  return {};
}

Expected<Drive> ReadDriveFile(const std::string& path, const LoadOptions& opt) {
  auto mapping = std::make_shared<MappedFile>(path);
  const MappedFile& file = *mapping;
  if (!file.ok()) return IoError(path, "cannot open for reading");
  Reader r(file, path);
  char magic[8];
  if (Status s = r.Raw(magic, 8, "magic"); !s) return s.error();
  if (std::memcmp(magic, kMagic, 8) != 0) return BadInput(path, 0, "magic", "not a sinsid drive file (.sdrv)");
  uint32_t version = 0, hbytes = 0;
  if (Status s = r.Pod(&version, "version"); !s) return s.error();
  if (version != kDriveFileVersion) {
    return BadInput(path, 0, "version", "unsupported drive file version " + std::to_string(version) +
                                            " (this build reads " + std::to_string(kDriveFileVersion) + ")");
  }
  if (Status s = r.Pod(&hbytes, "header"); !s) return s.error();
  if (hbytes > kMaxHeaderBytes || (16 + hbytes) % 8 != 0) return BadInput(path, 0, "header", "absurd header size");
  std::string hs(hbytes, '\0');
  if (Status s = r.Raw(hs.data(), hbytes, "header"); !s) return s.error();
  nlohmann::json h = nlohmann::json::parse(hs, nullptr, /*allow_exceptions=*/false);
  if (h.is_discarded() || !h.is_object()) return BadInput(path, 0, "header", "header JSON does not parse");

  Drive d;
  auto meta = MetadataFromJson(h.value("meta", nlohmann::json::object()), path);
  if (!meta) return meta.error();
  d.meta = std::move(*meta);
  const std::string gs = h.value("gyro_signal", ""), as = h.value("accel_signal", "");
  if (gs == GyroName(GyroSignal::kAngularRate_radps)) d.imu.gyro_signal = GyroSignal::kAngularRate_radps;
  else if (gs == GyroName(GyroSignal::kAngleIncrement_rad)) d.imu.gyro_signal = GyroSignal::kAngleIncrement_rad;
  else return BadInput(path, 0, "gyro_signal", "unknown value '" + gs + "'");
  if (as == AccelName(AccelSignal::kSpecificForce_mps2)) d.imu.accel_signal = AccelSignal::kSpecificForce_mps2;
  else if (as == AccelName(AccelSignal::kVelocityIncrement_mps)) d.imu.accel_signal = AccelSignal::kVelocityIncrement_mps;
  else return BadInput(path, 0, "accel_signal", "unknown value '" + as + "'");

  const uint64_t file_size = file.size();
  XXH3_state_t* trailer = XXH3_createState();
  XXH3_64bits_reset(trailer);
  XXH3_64bits_update(trailer, hs.data(), hs.size());
  std::unique_ptr<XXH3_state_t, decltype(&XXH3_freeState)> trailer_guard(trailer, &XXH3_freeState);

  // The four sections, in file order: structure first (tags, sizes,
  // alignment), then the checksums, then the content checks.
  struct Section {
    const char* tag;
    size_t elem;
    const char* src = nullptr;
    uint64_t count = 0, bytes = 0, stored = 0, actual = 0;
  };
  std::array<Section, 4> sec{{{"IMU_REC ", sizeof(ImuRecord)},
                              {"IMU_TMP ", sizeof(ImuTemperature)},
                              {"IMU_STA ", sizeof(uint16_t)},
                              {"GNSS_EP ", sizeof(GnssDiskRecord)}}};
  for (Section& x : sec) {
    char t[8];
    const std::string name(x.tag, 8);
    if (Status s = r.Raw(t, 8, "section " + name); !s) return s.error();
    if (std::memcmp(t, x.tag, 8) != 0) return BadInput(path, 0, "section " + name, "missing or out of order");
    if (Status s = r.Pod(&x.count, "section " + name); !s) return s.error();
    if (Status s = r.Pod(&x.bytes, "section " + name); !s) return s.error();
    if (x.count > file_size / x.elem + 1 || x.bytes != x.count * x.elem || x.bytes > file_size) {
      return BadInput(path, 0, "section " + name, "size fields are inconsistent (corrupt file)");
    }
    const char* pad = nullptr;
    if (Status s = r.Span(&x.src, x.bytes, "section " + name); !s) return s.error();
    if (Status s = r.Span(&pad, (8 - x.bytes % 8) % 8, "section " + name); !s) return s.error();
    if (reinterpret_cast<uintptr_t>(x.src) % alignof(double) != 0) {
      return BadInput(path, 0, "section " + name, "misaligned section (corrupt file)");
    }
    if (Status s = r.Pod(&x.stored, "section " + name); !s) return s.error();
  }
  char end[8];
  uint64_t th = 0;
  if (Status s = r.Raw(end, 8, "trailer"); !s) return s.error();
  if (std::memcmp(end, "END     ", 8) != 0) return BadInput(path, 0, "trailer", "missing end marker");
  if (Status s = r.Pod(&th, "trailer"); !s) return s.error();

  // Zero-copy: the samples stay in the mapped page cache (see sample_array.hpp).
  auto view = [&](const Section& x, auto& out) {
    using T = typename std::decay_t<decltype(out)>::value_type;
    T* first = reinterpret_cast<T*>(const_cast<char*>(x.src));
    if constexpr (std::is_same_v<std::decay_t<decltype(out)>, SampleArray<T>>) {
      out = SampleArray<T>::View(mapping, first, x.count);
    } else {
      out.assign(first, first + x.count);
    }
  };
  auto hash = [](Section& x) { x.actual = XXH3_64bits(x.src, x.bytes); };
  // LoadOptions::check_threads: the IMU records and temperatures (nearly
  // all the bytes) are hashed on a second thread while this one hashes the
  // rest and checks the content, which takes about as long. The same
  // checks, reported in the same order as serially: a checksum mismatch
  // (file order) before any content error.
  auto hash_imu = [&] {
    hash(sec[0]);
    hash(sec[1]);
  };
  std::jthread imu_hash;  // joined on every way out
  if (opt.check_threads >= 2 && sec[0].bytes >= (size_t{8} << 20)) {
    imu_hash = std::jthread(hash_imu);
  } else {
    hash_imu();
  }
  for (size_t k = 2; k < sec.size(); ++k) hash(sec[k]);
  std::vector<GnssDiskRecord> g;
  view(sec[0], d.imu.records);
  view(sec[1], d.imu.temperature);
  view(sec[2], d.imu.status);
  view(sec[3], g);
  d.gnss.resize(g.size());
  for (size_t i = 0; i < g.size(); ++i) d.gnss[i] = FromDisk(g[i]);
  const Status content = ValidateDrive(d, path, opt);
  if (imu_hash.joinable()) imu_hash.join();
  for (const Section& x : sec) {
    if (x.stored != x.actual) return BadInput(path, 0, "section " + std::string(x.tag, 8), "checksum mismatch (corrupt file)");
    XXH3_64bits_update(trailer, &x.actual, sizeof x.actual);
  }
  if (th != XXH3_64bits_digest(trailer)) return BadInput(path, 0, "trailer", "checksum mismatch (corrupt file)");
  if (!content) return content.error();
  // The stored content digest, when present and well formed (64 lower-case
  // hex digits); anything else is ignored and the digest computed on demand.
  if (auto it = h.find("content_sha256"); it != h.end() && it->is_string()) {
    const std::string v = it->get<std::string>();
    const bool hex = v.size() == 64 && std::all_of(v.begin(), v.end(), [](char ch) {
                       return (ch >= '0' && ch <= '9') || (ch >= 'a' && ch <= 'f');
                     });
    if (hex) d.content_sha256 = v;
  }
  return d;
}

}  // namespace sinsid::io
