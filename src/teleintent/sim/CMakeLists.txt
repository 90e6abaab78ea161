add_library(teleintent_sim pick_place.cpp operator_style.cpp trajectory.cpp simulate.cpp depth_camera.cpp grasp.cpp)
target_link_libraries(teleintent_sim PUBLIC teleintent_data teleintent_core)
