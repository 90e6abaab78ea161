# Few test executables (each libtorch link and load costs seconds): one Catch2
# binary, its main compiled once, registered with ctest per tag so that every
# test has a label and a TIMEOUT (`ctest -L unit`, `ctest -L integration`).
find_package(Catch2 REQUIRED)
add_subdirectory(fuzz)  # the fuzz targets: corpus replay here, libFuzzer builds with TELEINTENT_FUZZ
add_library(teleintent_catch_main OBJECT catch_main.cpp)
target_link_libraries(teleintent_catch_main PUBLIC Catch2::Catch2)

# The unit label's files (no CLI run, no runtime/, sweep/ or ROS): the
# sanitizer build (scripts/sanitize.sh) compiles only these.
set(TELEINTENT_UNIT_TESTS test_config.cpp test_core.cpp test_h5_store.cpp test_fixtures.cpp test_trajectory.cpp
  test_baseline.cpp test_dist.cpp test_train.cpp test_grasp_math.cpp test_eval_meters.cpp)
if(TELEINTENT_SANITIZE)
  add_executable(teleintent_tests ${TELEINTENT_UNIT_TESTS} $<TARGET_OBJECTS:teleintent_catch_main>)
else()
  add_executable(teleintent_tests ${TELEINTENT_UNIT_TESTS}
    test_sim.cpp test_cli.cpp test_train_cli.cpp test_grasp.cpp test_sweep.cpp test_grasp_eval.cpp test_reproduce.cpp
    test_runtime.cpp test_parallel.cpp test_import.cpp test_assist.cpp
    $<TARGET_OBJECTS:teleintent_catch_main>)
  target_link_libraries(teleintent_tests PRIVATE teleintent_assist teleintent_runtime teleintent_sweep)
  add_dependencies(teleintent_tests teleintent)
endif()
target_link_libraries(teleintent_tests PRIVATE Catch2::Catch2 teleintent_train teleintent_models teleintent_sim teleintent_eval
  teleintent_baselines teleintent_data teleintent_core)
target_include_directories(teleintent_tests PRIVATE ${HDF5_INCLUDE_DIRS})  # test_h5_store.cpp edits files through the C API
target_link_libraries(teleintent_tests PRIVATE ${HDF5_LIBRARIES})
target_compile_definitions(teleintent_tests PRIVATE
  TELEINTENT_FIXTURES="${CMAKE_CURRENT_SOURCE_DIR}/fixtures"
  TELEINTENT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  TELEINTENT_CLI="$<TARGET_FILE:teleintent>")
target_precompile_headers(teleintent_tests REUSE_FROM teleintent_torch_pch)

function(teleintent_test name tags label timeout)
  if(TELEINTENT_SANITIZE)
    if(NOT label STREQUAL "unit")
      return()  # the sanitizer build has the unit tests only
    endif()
    # ASan serves every allocation above 128 KB with a fresh mmap, so libtorch
    # training steps run about 5x slower there (the AE overfit test: 90 s, 17 s in Release).
    math(EXPR timeout "${timeout} * 3")
  endif()
  add_test(NAME ${name} COMMAND teleintent_tests "${tags}" --order decl)
  # COST: ctest -j starts the tests with the longest time limit first, so that
  # a long one does not start last.
  set_tests_properties(${name} PROPERTIES LABELS "${label}" TIMEOUT ${timeout} COST ${timeout}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
endfunction()

teleintent_test(core.config        "[config]"     unit        60)
teleintent_test(core.util          "[core]"       unit        60)
teleintent_test(data.h5_store      "[h5]"         unit        60)
teleintent_test(data.fixtures      "[fixtures]"   unit        60)
teleintent_test(sim.trajectory     "[trajectory]" unit        60)
teleintent_test(sim.pick_place     "[sim]"        integration 300)
teleintent_test(baselines.goal_posterior "[baseline]" unit    120)
teleintent_test(cli                "[cli]"        integration 300)
teleintent_test(dist.beta          "[dist]"       unit        60)
teleintent_test(eval.meters        "[eval_meters]" unit       60)
teleintent_test(train.pipeline     "[train]"      unit        120)
teleintent_test(train.cli          "[train_cli]"  integration 600)
teleintent_test(train.parallel     "[parallel]"   integration 600)
teleintent_test(data.import       "[import]"     integration 300)
if(TELEINTENT_HAVE_ROS)
  # ROS 1: bag import (no master) and the node against roscore on 127.0.0.1.
  target_sources(teleintent_tests PRIVATE test_rosbag.cpp)
  target_link_libraries(teleintent_tests PRIVATE teleintent_ros_layer)
  target_sources(teleintent_tests PRIVATE test_ros_node.cpp)
  set_source_files_properties(test_rosbag.cpp test_ros_node.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
  add_executable(ros_episode_player ros_episode_player.cpp)
  target_link_libraries(ros_episode_player PRIVATE teleintent_ros_layer teleintent_data)
  target_compile_definitions(teleintent_tests PRIVATE TELEINTENT_ROS_PLAYER="$<TARGET_FILE:ros_episode_player>")
  add_dependencies(teleintent_tests ros_episode_player teleintent_ros)
  teleintent_test(ros.bag_import   "[rosbag]"     integration 300)
  if(ROSCORE_EXECUTABLE)
    teleintent_test(ros.node       "[ros_node]"   integration 300)
  else()
    message(WARNING "roscore not found (python3-roslaunch): the ROS node integration test is not registered")
  endif()
endif()
# Only the torch-facing tests use the precompiled torch header.
set_source_files_properties(test_config.cpp test_core.cpp test_h5_store.cpp test_fixtures.cpp test_trajectory.cpp
  test_sim.cpp test_baseline.cpp test_cli.cpp test_import.cpp test_grasp.cpp test_sweep.cpp test_grasp_eval.cpp test_reproduce.cpp
  test_eval_meters.cpp test_assist.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
teleintent_test(sim.grasp          "[grasp]"      integration 300)
teleintent_test(sweep             "[sweep]"      integration 300)
teleintent_test(grasp.math        "[grasp_math]" unit        120)
teleintent_test(grasp.eval        "[grasp_eval]" integration 300)
teleintent_test(reproduce         "[reproduce]"  integration 600)
teleintent_test(runtime           "[runtime]"    integration 300)
teleintent_test(assist            "[assist]"     integration 300)
