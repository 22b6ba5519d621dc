#pragma once
// Each subcommand lives in its own cmd_<name>.cpp and registers a callback.
#include <CLI/CLI.hpp>

#include <functional>
#include <iostream>

#include "sinsid/core/status.hpp"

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

void RegisterAll(CLI::App& app, CommandRegistry& reg);

}  // namespace sinsid::cli
