// sinsid command-line front end: thin CLI11 wrappers around the core library.
#include <CLI/CLI.hpp>

#include <iostream>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"sinsid: identification of strapdown inertial-satellite navigation error parameters"};
  app.set_version_flag("--version", std::string("sinsid ") + SINSID_VERSION);
  app.require_subcommand(1);
  sinsid::cli::CommandRegistry reg;
  sinsid::cli::RegisterAll(app, reg);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;  // bad usage: exit status 2
  }
  return reg.Run();
}
