# The CLI: a thin front end, one file per subcommand.
add_executable(teleintent main.cpp common.cpp cmd_simulate.cpp cmd_inspect.cpp cmd_train.cpp cmd_eval.cpp cmd_sweep.cpp cmd_reproduce.cpp
  cmd_predict.cpp cmd_bench.cpp cmd_import.cpp cmd_assist.cpp)
target_link_libraries(teleintent PRIVATE teleintent_assist teleintent_runtime teleintent_sweep teleintent_train teleintent_sim teleintent_eval teleintent_baselines teleintent_data
  teleintent_core CLI11::CLI11 torch)
set_target_properties(teleintent PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
set_source_files_properties(main.cpp common.cpp cmd_simulate.cpp cmd_inspect.cpp cmd_sweep.cpp cmd_reproduce.cpp cmd_import.cpp cmd_assist.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
target_precompile_headers(teleintent REUSE_FROM teleintent_torch_pch)
if(TELEINTENT_HAVE_ROS)
  target_link_libraries(teleintent PRIVATE teleintent_ros_layer)  # import rosbag
endif()
