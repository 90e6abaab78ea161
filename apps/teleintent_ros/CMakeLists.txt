# The ROS 1 node (optional: built when the ROS packages are found).
add_executable(teleintent_ros main.cpp)
target_link_libraries(teleintent_ros PRIVATE teleintent_ros_layer CLI11::CLI11)
set_target_properties(teleintent_ros PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
