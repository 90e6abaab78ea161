add_library(teleintent_train trainer.cpp callbacks.cpp beta_seq_task.cpp
  blended_task.cpp autoencoder_task.cpp mdn_task.cpp parallel.cpp)
target_link_libraries(teleintent_train PUBLIC teleintent_runs teleintent_models teleintent_dist teleintent_baselines teleintent_data
  teleintent_core torch)
target_precompile_headers(teleintent_train REUSE_FROM teleintent_torch_pch)
# c10d's Gloo process group (in Debian's libtorch, headers gated by USE_C10D_GLOO);
# the one file that includes it skips the shared torch PCH.
set_source_files_properties(parallel.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON COMPILE_DEFINITIONS USE_C10D_GLOO=1)
