add_library(teleintent_runtime fused.cpp target_predictor.cpp grasp_predictor.cpp stdin_protocol.cpp)
target_link_libraries(teleintent_runtime PUBLIC teleintent_runs teleintent_baselines teleintent_dist teleintent_data
  teleintent_core torch nlohmann_json::nlohmann_json PRIVATE blas)
# cblas.h of the OpenBLAS development package (Debian: libopenblas-dev)
find_path(CBLAS_INCLUDE_DIR cblas.h PATHS /usr/include/x86_64-linux-gnu/openblas-pthread /usr/include/x86_64-linux-gnu
  REQUIRED)
target_include_directories(teleintent_runtime PRIVATE ${CBLAS_INCLUDE_DIR})
target_precompile_headers(teleintent_runtime REUSE_FROM teleintent_torch_pch)
# The fused kernels are torch-free and compiled with -O3 (hot loops vectorised per target clone).
# -fno-trapping-math lets GCC if-convert the clamps of the polynomial exp (it
# refuses to speculate possibly trapping FP compares otherwise) so the gate
# loops vectorise; unlike -ffast-math it keeps NaN and infinity semantics.
set_source_files_properties(fused.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON COMPILE_OPTIONS "-O3;-fno-trapping-math")
