add_library(teleintent_core
  config.cpp
  error.cpp
  logging.cpp
  progress.cpp
  rng.cpp
  run_dir.cpp
  stats.cpp
  threads.cpp
  plot.cpp)
target_include_directories(teleintent_core PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(teleintent_core
  PUBLIC yaml-cpp spdlog::spdlog Threads::Threads
  PRIVATE torch ${CMAKE_DL_LIBS})
target_compile_definitions(teleintent_core PRIVATE
  TELEINTENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TELEINTENT_GIT_COMMIT="${TELEINTENT_GIT_COMMIT}"
  TELEINTENT_VERSION="${PROJECT_VERSION}")
