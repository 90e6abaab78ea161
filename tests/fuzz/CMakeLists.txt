# Fuzz targets (tests/fuzz/README.md). Each fuzz_<name>.cpp defines
# LLVMFuzzerTestOneInput and is built twice:
#   - in every build, as fuzz_replay_<name> (replay_main.cpp): ctest replays the
#     committed corpus corpus/<name>/ once, in name order (no exploration);
#   - with -DTELEINTENT_FUZZ=ON and clang (scripts/fuzz.sh), as fuzz_<name>
#     linked with libFuzzer, ASan and UBSan, for exploration.
set(TELEINTENT_FUZZ_TARGETS config stdin csv ros_decode episode)
set(TELEINTENT_FUZZ_SRC ${PROJECT_SOURCE_DIR}/src/teleintent)

function(teleintent_fuzz_deps target name)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_compile_definitions(${target} PRIVATE TELEINTENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    TELEINTENT_FIXTURES="${PROJECT_SOURCE_DIR}/tests/fixtures")
  if(name STREQUAL "config")
    target_link_libraries(${target} PRIVATE teleintent_sim teleintent_data teleintent_core)
  elseif(name STREQUAL "stdin")
    # the protocol alone, not the torch-linked runtime library
    target_sources(${target} PRIVATE ${TELEINTENT_FUZZ_SRC}/runtime/stdin_protocol.cpp)
    target_link_libraries(${target} PRIVATE teleintent_data teleintent_core nlohmann_json::nlohmann_json)
  elseif(name STREQUAL "ros_decode")
    target_sources(${target} PRIVATE ${TELEINTENT_FUZZ_SRC}/ros/msg_decode.cpp)
    target_link_libraries(${target} PRIVATE teleintent_core)
  elseif(name STREQUAL "csv")
    target_link_libraries(${target} PRIVATE teleintent_data teleintent_core)
  elseif(name STREQUAL "episode")
    target_include_directories(${target} PRIVATE ${HDF5_INCLUDE_DIRS})
    target_link_libraries(${target} PRIVATE teleintent_data teleintent_core ${HDF5_LIBRARIES})
  endif()
endfunction()

foreach(name IN LISTS TELEINTENT_FUZZ_TARGETS)
  if(TELEINTENT_FUZZ)
    add_executable(fuzz_${name} fuzz_${name}.cpp)
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
    teleintent_fuzz_deps(fuzz_${name} ${name})
    list(APPEND TELEINTENT_FUZZERS fuzz_${name})
  else()
    add_executable(fuzz_replay_${name} fuzz_${name}.cpp replay_main.cpp)
    teleintent_fuzz_deps(fuzz_replay_${name} ${name})
    add_test(NAME fuzz.${name} COMMAND fuzz_replay_${name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(fuzz.${name} PROPERTIES LABELS unit TIMEOUT 120 WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  endif()
endforeach()
if(TELEINTENT_FUZZ)
  add_custom_target(fuzz_all DEPENDS ${TELEINTENT_FUZZERS})
endif()
