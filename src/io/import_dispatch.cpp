// Import(): format name -> importer.
#include <string>
#include <vector>

#include "sinsid/io/importers.hpp"

namespace sinsid::io {

Expected<ImportResult> Import(const std::string& format, const std::vector<std::string>& in,
                              const LoadOptions& opt) {
  auto usage = [&](const std::string& msg) { return Error{ErrorCode::kBadUsage, "", 0, "", format + ": " + msg}; };
  if (format == "gnss-ins-sim") {
    if (in.size() != 1) return usage("expects one folder");
    return ImportGnssInsSim(in[0], opt);
  }
  if (format == "kf-gins") {
    if (in.empty() || in.size() > 2) return usage("expects IMU_FILE [GNSS_FILE]");
    return ImportKfGins(in[0], in.size() == 2 ? in[1] : std::string(), opt);
  }
  if (format == "rtklib-pos") {
    if (in.size() != 1) return usage("expects one .pos file");
    return ImportRtklibPos(in[0], opt);
  }
  if (format == "csv") {
    if (in.size() < 2) return usage("expects MAPPING.json DATA...");
    return ImportCsv(in[0], std::vector<std::string>(in.begin() + 1, in.end()), opt);
  }
  if (format == "comma2k19") {
    if (in.size() != 1) return usage("expects one segment folder");
    return ImportComma2k19(in[0], opt);
  }
  std::string names;
  for (const auto& f : ImportFormats()) names += (names.empty() ? "" : ", ") + f;
  return Error{ErrorCode::kBadUsage, "", 0, "format", "unknown import format '" + format + "' (" + names + ")"};
}

std::vector<std::string> ImportFormats() { return {"gnss-ins-sim", "kf-gins", "rtklib-pos", "csv", "comma2k19"}; }

}  // namespace sinsid::io
