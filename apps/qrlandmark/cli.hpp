// The qrlandmark command-line tool: each subcommand lives in its own cmd_*.cpp and registers
// itself with a static Registrar, so commands are added without touching main.cpp.
//
// Conventions (every command): --help; exit 0 on success, 1 on a runtime failure, 2 on a usage
// error; errors on stderr naming what is wrong; outputs written atomically.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>

#include "qrlandmark/camera.hpp"

namespace qrl::cli {

using Setup = std::function<void(CLI::App& root)>;

struct Registrar {
  // `order` sorts the commands in --help.
  Registrar(int order, Setup setup);
};

// The subcommand `name` of `parent`, created on first use: lets several files add children to a
// shared group such as `eval` (eval pose, eval detect, eval servo) or `calibrate`.
CLI::App& group(CLI::App& parent, const std::string& name, const std::string& description);

// Progress and warnings go to stderr.
void warn(const std::string& message);

// The camera of a --camera flag (every command the same way): 'paper', or a camera_info YAML file.
// A value that is neither is a usage error (qrl::UsageError, exit 2); a file that is no valid
// camera_info is a runtime failure (qrl::Error, exit 1).
camera::Camera camera_flag(const std::string& flag, const std::string& value);

}  // namespace qrl::cli
