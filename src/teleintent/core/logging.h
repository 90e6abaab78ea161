// spdlog set-up: a console sink (stderr) and, inside a run folder, a file sink.
#pragma once
#include <spdlog/spdlog.h>

#include <string>

namespace teleintent::logging {

// level: trace|debug|info|warn|error|off. Replaces the default logger.
void init(const std::string& level, const std::string& log_file = "");
// Adds a file sink (the run folder's log.txt) to the current default logger;
// the first one also receives the lines logged since init (up to 512).
void add_file(const std::string& log_file);

}  // namespace teleintent::logging
