# One library target per layer; each folder adds its own sources.
# Shared precompiled header for the translation units that need torch: a tiny
# target builds it once and every torch-heavy layer reuses it (REUSE_FROM), so
# <torch/torch.h> costs ~4 s instead of ~17 s per file.
add_library(teleintent_torch_pch STATIC torch_pch.cpp)
target_link_libraries(teleintent_torch_pch PUBLIC torch)
target_precompile_headers(teleintent_torch_pch PUBLIC torch_pch.h)

add_subdirectory(core)
add_subdirectory(data)
add_subdirectory(sim)
add_subdirectory(dist)
add_subdirectory(baselines)
add_subdirectory(models)
add_subdirectory(runs)
add_subdirectory(train)
add_subdirectory(eval)
add_subdirectory(runtime)
add_subdirectory(sweep)
add_subdirectory(assist)
# ROS 1 bag import and the teleintent_ros node: built when Debian's ROS
# packages are found (scripts/setup.sh installs them); -DTELEINTENT_ROS=OFF skips.
if(TELEINTENT_HAVE_ROS)
  add_subdirectory(ros)
endif()
