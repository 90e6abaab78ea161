add_library(teleintent_data episode.cpp features.cpp h5_store.cpp)
target_link_libraries(teleintent_data PUBLIC teleintent_core PRIVATE ${HDF5_CXX_LIBRARIES} ${HDF5_LIBRARIES})
target_include_directories(teleintent_data PRIVATE ${HDF5_INCLUDE_DIRS})
