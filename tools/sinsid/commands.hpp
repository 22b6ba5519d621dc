#pragma once
// Each subcommand lives in its own cmd_<name>.cpp and registers a callback.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <string>

#include "sinsid/core/status.hpp"
#include "sinsid/io/drive.hpp"
#include "sinsid/replay/preset.hpp"

namespace sinsid::cli {

/// Holds the action of the chosen subcommand; Run() returns the exit status
/// (0 ok, 2 bad usage/input, 1 other failure).
struct CommandRegistry {
  std::function<int()> action;
  int Run() const { return action ? action() : 2; }
};

/// Print an error to stderr and return its exit status.
inline int Fail(const Error& e) {
  std::cerr << "sinsid: error: " << e.ToString() << "\n";
  return e.ExitStatus();
}

/// Write a small text output file; an existing file only with `force`.
inline Status WriteText(const std::filesystem::path& p, const std::string& text, bool force) {
  if (std::filesystem::exists(p) && !force) return IoError(p.string(), "exists (use --force to overwrite)");
  std::ofstream f(p);
  if (!f || !(f << text)) return IoError(p.string(), "cannot write");
  return {};
}

/// replay::ResolveConfigPreset, its note on stderr.
inline Status ResolvePresetCli(const std::string& preset, const std::string& config_path,
                               const std::vector<const io::DriveMetadata*>& drives, nlohmann::json* j) {
  std::string note;
  if (Status s = replay::ResolveConfigPreset(preset, config_path, drives, j, &note); !s) return s;
  if (!note.empty()) std::cerr << note << "\n";
  return {};
}

void RegisterAll(CLI::App& app, CommandRegistry& reg);

/// UTC now, RFC 3339 to the second (qa.json's started_utc).
inline std::string UtcNowSeconds() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace sinsid::cli
