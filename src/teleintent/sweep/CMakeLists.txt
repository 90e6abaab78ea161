add_library(teleintent_sweep sweep.cpp reproduce.cpp stage_scheduler.cpp grasp_ablation.cpp report_yaml.cpp)
target_link_libraries(teleintent_sweep PUBLIC teleintent_core)
