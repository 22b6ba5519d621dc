#pragma once
// Private helpers of the text importers, and parse-from-buffer entry points of
// every parser (used by the importers, the tests and the fuzz targets).
// Not installed; namespace sinsid::io::internal.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sinsid/core/status.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/io/importers.hpp"
#include "sinsid/io/validate.hpp"

namespace sinsid::io::internal {

// ---------------------------------------------------------------- files, lines

/// The whole file (IoError "cannot open" when missing or unreadable).
Expected<std::string> ReadFileBytes(const std::string& path);

/// Walks a text buffer line by line (LF or CRLF; a trailing '\r' is dropped).
class LineCursor {
 public:
  explicit LineCursor(std::string_view text) : text_(text) {}
  /// Next line (without terminator); false at the end of the buffer.
  bool Next(std::string_view* line);
  /// 1-based number of the line last returned by Next().
  [[nodiscard]] int64_t line_no() const { return line_no_; }
  /// The line last returned had no terminating newline (end of file).
  [[nodiscard]] bool unterminated() const { return unterminated_; }

 private:
  std::string_view text_;
  size_t pos_ = 0;
  int64_t line_no_ = 0;
  bool unterminated_ = false;
};

bool IsBlank(std::string_view s);
std::string_view Trim(std::string_view s);

/// Delimiter value meaning "runs of blanks (space, tab)".
inline constexpr char kWhitespace = 0;

/// Splits `line` at `delim` (or blank runs for kWhitespace). Stores up to
/// `max_fields` fields and returns the total number of fields (may exceed
/// max_fields). Fields are trimmed of surrounding blanks.
size_t SplitFields(std::string_view line, char delim, std::string_view* fields, size_t max_fields);

enum class NumStatus { kOk, kEmpty, kNotNumber, kNonFinite, kOutOfRange };
/// Parses a whole field as a double (std::from_chars; leading '+' allowed).
NumStatus ParseDouble(std::string_view s, double* v);
/// Parses a whole field as a signed 64-bit integer.
NumStatus ParseInt64(std::string_view s, int64_t* v);
/// The Error for a field that did not parse.
Error NumberError(const std::string& file, int64_t line, const std::string& field, std::string_view text,
                  NumStatus st);

/// Parses `n` numeric fields `fields[0..n)` named by `names` into `out`.
/// Returns the first error.
Status ParseNumbers(const std::string_view* fields, size_t n, const char* const* names, const std::string& file,
                    int64_t line, double* out);

/// Error for a record with the wrong number of fields. `names` names the
/// expected columns (n_expected of them).
Error ColumnCountError(const std::string& file, int64_t line, size_t n_got, size_t n_expected,
                       const char* const* names, bool unterminated);

/// Shortest round-trip decimal text of v (std::to_chars).
void AppendDouble(std::string* out, double v);
/// Fixed 9-decimal seconds from nanoseconds (exact).
void AppendSecondsNs(std::string* out, TimeNs t_ns);

/// Adds a SourceFile (with SHA-256) to the metadata.
Status AddSource(DriveMetadata* meta, const std::string& path, const std::string& role);
/// Nominal rates from the median where zero, then FindGaps().
void FinishImport(ImportResult* r, const LoadOptions& opt);

/// Days from 1970-01-01 of a proleptic Gregorian date (H. Hinnant's algorithm).
int64_t DaysFromCivil(int64_t y, unsigned m, unsigned d);
/// Seconds between the Unix epoch and the GPS epoch 1980-01-06 (no leap seconds:
/// both counted on the GPS time scale, as RTKLIB's gtime_t does for GPST).
inline constexpr int64_t kGpsEpochUnix_s = 315964800;
inline constexpr int64_t kSecondsPerWeek = 604800;

// ------------------------------------------------------------ parser entry points

/// KF-GINS IMU text (7 columns) into `imu` (increments, FRD).
Status ParseKfGinsImu(std::string_view text, const std::string& file, const LoadOptions& opt,
                      LoadReport* report, ImuSeries* imu);
/// KF-GINS GNSS text (7 or 13 columns; the first data line decides, all must agree).
Status ParseKfGinsGnss(std::string_view text, const std::string& file, const LoadOptions& opt,
                       LoadReport* report, std::vector<GnssEpoch>* gnss);

/// RTKLIB .pos text. Appends epochs; Q = 0 epochs are dropped and counted.
Status ParseRtklibPos(std::string_view text, const std::string& file, const LoadOptions& opt,
                      LoadReport* report, std::vector<GnssEpoch>* gnss);

/// The six gnss-ins-sim files (already read) and the optional truth/meta.json.
struct GnssInsSimTexts {
  std::string folder;  ///< for file names in errors
  std::string_view time, gyro, accel, gps_time, gps, visibility;
  std::optional<std::string_view> meta_json;
};
Status ParseGnssInsSim(const GnssInsSimTexts& in, const LoadOptions& opt, Drive* drive, LoadReport* report);

/// RTKLIB time-tag file (stream.c, "TIMETAG RTKLIB ..." header):
///   char[60] header | u32 tick_f | u32 time (GPST, Unix-style epoch) |
///   f64 fractional s | { u32 tick_ms since start, u32 byte offset }*
struct TimeTag {
  std::string header;        ///< ASCII part of the 60-byte header
  uint32_t tick_f = 0;       ///< receiver tick at file open (ms)
  TimeNs start_gpst_ns = 0;  ///< start time, GPS time since 1980-01-06
  uint32_t last_tick_ms = 0; ///< tick of the last record (ms since start)
  size_t n_records = 0;
};
Expected<TimeTag> ParseTimeTag(std::string_view bytes, const std::string& file);

/// A parsed CSV mapping (one stream); see import_csv.cpp for the JSON schema.
struct CsvColumn {
  int index = -1;       ///< 0-based; resolved from `name` when a header is read
  std::string name;     ///< header name (empty: by index)
};
struct CsvTriad {
  CsvColumn col[3];
  double scale = 1.0;   ///< SI per file unit
  double offset = 0.0;  ///< subtracted before scaling (file units; raw counts)
  bool increment = false;
  bool present = false;
};
struct CsvMapping {
  std::string name;
  std::string where;          ///< mapping file (and array index) for errors
  char delimiter = ',';
  int skip_lines = 0;
  bool header = false;
  int exact_columns = 0;       ///< fields per record; 0: at least the highest mapped column
  std::string comment_prefix;  ///< lines starting with it are ignored (empty: none)
  CsvColumn time;
  double time_scale_ns = 1.0;  ///< ns per time unit
  std::string time_base = "unknown";
  bool use_tag = false;
  std::string tag_path;        ///< relative to the data file's folder; empty: DATA.tag
  bool is_imu = false;         ///< else GNSS
  CsvTriad gyro, accel;
  // GNSS
  CsvColumn lat, lon, height;
  double angle_scale = kDegToRad;  ///< lat/lon unit to rad
  bool height_msl = false;
  CsvTriad vel, sigma_pos, sigma_vel;  ///< columns in `frame` order
  std::string frame = "ned";           ///< "ned", "enu" or "neu"
  bool has_mounting = false;
  Quat q_b_s = Quat::Identity();
  std::string preset;  ///< IMU grade preset named by the mapping (IMU streams), or empty
};
Expected<std::vector<CsvMapping>> ParseCsvMapping(std::string_view json_text, const std::string& file);
/// Parses one data stream into `drive` (IMU or GNSS part); `tag` maps the time
/// column (ms counter) to GPST when non-null.
Status ParseCsvStream(std::string_view text, const std::string& file, const CsvMapping& m, const TimeTag* tag,
                      const LoadOptions& opt, LoadReport* report, Drive* drive);

/// NumPy .npy (v1/v2/v3), dtype '<f8', C or Fortran order, 1-D or 2-D; data
/// returned in C (row-major) order.
struct NpyArray {
  size_t rows = 0, cols = 0;  ///< 1-D arrays: cols = 1
  bool one_d = false;
  std::vector<double> data;
  [[nodiscard]] double at(size_t r, size_t c) const { return data[r * cols + c]; }
};
Expected<NpyArray> ParseNpy(std::string_view bytes, const std::string& file);

}  // namespace sinsid::io::internal
