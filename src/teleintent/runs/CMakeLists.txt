# Trained runs as eval/, runtime/ and ros/ read them (and train/ writes them):
# the resolved run configs, the feature/window pipelines, checkpoint reading
# and writing, loading a run and per-step inference.
add_library(teleintent_runs checkpoint.cpp target_data.cpp target_batches.cpp beta_seq_run.cpp model_kinds.cpp blended_run.cpp
  autoencoder_run.cpp mdn_run.cpp)
target_link_libraries(teleintent_runs PUBLIC teleintent_models teleintent_dist teleintent_baselines teleintent_data
  teleintent_core torch PRIVATE PkgConfig::MINIZIP)
target_precompile_headers(teleintent_runs REUSE_FROM teleintent_torch_pch)
