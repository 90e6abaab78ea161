add_library(teleintent_core
  config.cpp
  allocator.cpp
  error.cpp
  logging.cpp
  progress.cpp
  rng.cpp
  run_dir.cpp
  stats.cpp
  threads.cpp
  plot.cpp
  parallel.cpp
  hash.cpp
  process.cpp
  table.cpp
  json.cpp
  signals.cpp)
target_include_directories(teleintent_core PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(teleintent_core
  PUBLIC yaml-cpp spdlog::spdlog Threads::Threads nlohmann_json::nlohmann_json
  PRIVATE torch ${CMAKE_DL_LIBS})
# Provenance constants only where they are used, so a new commit (which changes
# TELEINTENT_GIT_COMMIT at configure time) recompiles one file, not the layer.
set_source_files_properties(run_dir.cpp PROPERTIES COMPILE_DEFINITIONS
  "TELEINTENT_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\";TELEINTENT_GIT_COMMIT=\"${TELEINTENT_GIT_COMMIT}\";TELEINTENT_VERSION=\"${PROJECT_VERSION}\"")
