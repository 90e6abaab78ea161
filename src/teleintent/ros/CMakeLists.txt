# ROS 1 layer: message decoding, the topic spec, bag import and the node.
# torch-free translation units (no PCH); ROS headers stay in this layer.
set(TELEINTENT_ROS_INCLUDES "")
set(TELEINTENT_ROS_LIBS "")
foreach(pkg IN LISTS TELEINTENT_ROS_PACKAGES)
  list(APPEND TELEINTENT_ROS_INCLUDES ${${pkg}_INCLUDE_DIRS})
  list(APPEND TELEINTENT_ROS_LIBS ${${pkg}_LIBRARIES})
endforeach()
list(REMOVE_DUPLICATES TELEINTENT_ROS_INCLUDES)
add_library(teleintent_ros_layer msg_decode.cpp topic_spec.cpp fields.cpp bag_import.cpp node.cpp)
target_include_directories(teleintent_ros_layer SYSTEM PUBLIC ${TELEINTENT_ROS_INCLUDES})
target_link_libraries(teleintent_ros_layer PUBLIC teleintent_assist teleintent_runtime teleintent_data teleintent_core ${TELEINTENT_ROS_LIBS})
target_compile_definitions(teleintent_ros_layer PUBLIC TELEINTENT_HAVE_ROS=1)
