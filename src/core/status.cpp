#include "sinsid/core/status.hpp"

namespace sinsid {

std::string Error::ToString() const {
  std::string s;
  if (!file.empty()) {
    s += file;
    if (line > 0) s += ":" + std::to_string(line);
    s += ": ";
  }
  if (!field.empty()) s += "field '" + field + "': ";
  s += message;
  return s;
}

int Error::ExitStatus() const {
  return (code == ErrorCode::kBadInput || code == ErrorCode::kBadUsage) ? 2 : 1;
}

Error BadInput(std::string file, int64_t line, std::string field, std::string message) {
  return Error{ErrorCode::kBadInput, std::move(file), line, std::move(field), std::move(message)};
}

Error IoError(std::string file, std::string message) {
  return Error{ErrorCode::kIo, std::move(file), 0, {}, std::move(message)};
}

}  // namespace sinsid
