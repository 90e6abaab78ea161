add_library(teleintent_eval dataset_summary.cpp figures.cpp episode_plots.cpp target_eval.cpp grasp_eval.cpp lstm_scores.cpp png_file.cpp)
find_package(OpenCV REQUIRED core imgproc imgcodecs)
target_link_libraries(teleintent_eval PRIVATE ${OpenCV_LIBS})
target_include_directories(teleintent_eval PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(teleintent_eval PUBLIC teleintent_runs teleintent_baselines teleintent_data teleintent_core)
target_precompile_headers(teleintent_eval REUSE_FROM teleintent_torch_pch)
# Only target_eval.cpp, grasp_eval.cpp and lstm_scores.cpp need torch; the rest skips the precompiled header.
set_source_files_properties(dataset_summary.cpp episode_plots.cpp figures.cpp png_file.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
