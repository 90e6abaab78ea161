add_library(teleintent_data episode.cpp features.cpp mirror.cpp grasp_hand.cpp h5_store.cpp episode_codec.cpp isolated_read.cpp import_spec.cpp csv_import.cpp)
find_package(ZLIB REQUIRED)
target_link_libraries(teleintent_data PUBLIC teleintent_core PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES} ZLIB::ZLIB)
target_include_directories(teleintent_data PRIVATE ${HDF5_INCLUDE_DIRS})
