add_library(teleintent_assist arbitration.cpp policy.cpp command_arbiter.cpp runtime_assist.cpp closed_loop.cpp
  assist_run.cpp)
target_link_libraries(teleintent_assist PUBLIC teleintent_runtime teleintent_eval teleintent_sim teleintent_runs
  teleintent_data teleintent_core)
# No torch header here: the predictors are behind runtime/target_predictor.h.
