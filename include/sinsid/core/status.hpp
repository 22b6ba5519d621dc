#pragma once
// Error handling for bad data (see conventions: bugs assert, bad data returns an
// Error naming file, record and field; library code never calls exit()).
#include <cstdint>
#include <string>
#include <utility>
#include <variant>

namespace sinsid {

enum class ErrorCode {
  kBadInput,   ///< malformed or physically absurd user data (CLI exit 2)
  kBadUsage,   ///< wrong arguments / config keys (CLI exit 2)
  kIo,         ///< file could not be opened, read or written (CLI exit 1)
  kNumerical,  ///< numerical failure (divergence, non-finite result) (CLI exit 1)
  kInternal,   ///< anything else (CLI exit 1)
};

/// A located error: "FILE:LINE: field 'F': message". line/record is 1-based
/// (0 = not applicable); for binary files `record` is the record index.
struct Error {
  ErrorCode code = ErrorCode::kInternal;
  std::string file;
  int64_t line = 0;
  std::string field;
  std::string message;

  /// Human-readable form used on stderr and in load reports.
  [[nodiscard]] std::string ToString() const;
  /// CLI exit status for this error: 2 for bad input/usage, 1 otherwise.
  [[nodiscard]] int ExitStatus() const;
};

Error BadInput(std::string file, int64_t line, std::string field, std::string message);
Error IoError(std::string file, std::string message);

/// Minimal expected<T, Error> (std::expected is C++23).
template <class T>
class Expected {
 public:
  Expected(T value) : v_(std::move(value)) {}          // NOLINT: implicit by design
  Expected(Error error) : v_(std::move(error)) {}      // NOLINT
  [[nodiscard]] bool ok() const { return v_.index() == 0; }
  explicit operator bool() const { return ok(); }
  T& value() & { return std::get<0>(v_); }
  const T& value() const& { return std::get<0>(v_); }
  T&& value() && { return std::get<0>(std::move(v_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  [[nodiscard]] const Error& error() const { return std::get<1>(v_); }

 private:
  std::variant<T, Error> v_;
};

/// Expected<void>
class Status {
 public:
  Status() = default;
  Status(Error error) : error_(std::move(error)), ok_(false) {}  // NOLINT
  [[nodiscard]] bool ok() const { return ok_; }
  explicit operator bool() const { return ok_; }
  [[nodiscard]] const Error& error() const { return error_; }

 private:
  Error error_;
  bool ok_ = true;
};

}  // namespace sinsid
