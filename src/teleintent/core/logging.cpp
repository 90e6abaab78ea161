#include "teleintent/core/logging.h"

#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>

#include "teleintent/core/error.h"

namespace teleintent::logging {

void init(const std::string& level, const std::string& log_file) {
  auto console = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
  console->set_pattern("[%H:%M:%S] %^%l%$ %v");
  auto logger = std::make_shared<spdlog::logger>("teleintent", console);
  const auto lvl = spdlog::level::from_str(level);
  if (lvl == spdlog::level::off && level != "off")
    throw ConfigError("config key 'log_level': expected one of trace|debug|info|warn|error|off, got '" + level + "'");
  logger->set_level(lvl);
  spdlog::set_default_logger(logger);
  if (!log_file.empty()) add_file(log_file);
}

void add_file(const std::string& log_file) {
  try {
    auto file = std::make_shared<spdlog::sinks::basic_file_sink_mt>(log_file, false);
    file->set_pattern("[%Y-%m-%d %H:%M:%S.%e] [%l] %v");
    spdlog::default_logger()->sinks().push_back(file);
    // Every line reaches the file when it is logged, so a run that is killed
    // or interrupted keeps its log up to that point (a few lines per epoch:
    // the flush costs nothing measurable).
    spdlog::default_logger()->flush_on(spdlog::level::trace);
  } catch (const spdlog::spdlog_ex& e) {
    throw IoError(log_file + ": cannot open log file: " + e.what());
  }
}

}  // namespace teleintent::logging
