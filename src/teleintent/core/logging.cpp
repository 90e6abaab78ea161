#include "teleintent/core/logging.h"

#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>

#include <algorithm>

#include "teleintent/core/error.h"

namespace teleintent::logging {

namespace {
// What was logged before the run folder existed (loading the inputs, their
// warnings): kept until add_file replays it into the folder's log, so the log
// holds the warnings about the inputs it was trained from. Bounded: a command
// that never opens a run folder (predict, bench) keeps only the last lines.
constexpr size_t kEarlyLines = 512;
std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> g_early;
}  // namespace

void init(const std::string& level, const std::string& log_file) {
  auto console = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
  console->set_pattern("[%H:%M:%S] %^%l%$ %v");
  g_early = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(kEarlyLines);
  auto logger = std::make_shared<spdlog::logger>("teleintent", spdlog::sinks_init_list{console, g_early});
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
    auto& sinks = spdlog::default_logger()->sinks();
    if (g_early) {  // the lines logged before this file existed, with their own times
      for (const auto& line : g_early->last_raw()) file->log(line);
      sinks.erase(std::remove(sinks.begin(), sinks.end(), g_early), sinks.end());
      g_early.reset();
    }
    sinks.push_back(file);
    // Every line reaches the file when it is logged, so a run that is killed
    // or interrupted keeps its log up to that point (a few lines per epoch:
    // the flush costs nothing measurable).
    spdlog::default_logger()->flush_on(spdlog::level::trace);
    file->flush();
  } catch (const spdlog::spdlog_ex& e) {
    throw IoError(log_file + ": cannot open log file: " + e.what());
  }
}

}  // namespace teleintent::logging
