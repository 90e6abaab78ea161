add_library(teleintent_models beta_lstm.cpp beta_gru.cpp grasp_models.cpp fused_lstm.cpp lstm_kernels.cpp)
target_link_libraries(teleintent_models PUBLIC torch)
target_include_directories(teleintent_models PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_precompile_headers(teleintent_models REUSE_FROM teleintent_torch_pch)
# The gate loops are torch-free, -O3 and vectorised per target clone (as runtime/fused.cpp).
set_source_files_properties(lstm_kernels.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON COMPILE_OPTIONS "-O3;-fno-trapping-math")
