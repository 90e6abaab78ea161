add_library(teleintent_sweep sweep.cpp reproduce.cpp)
target_link_libraries(teleintent_sweep PUBLIC teleintent_core)
