# Finds the ROS 1 that Debian 12 ships (issue 35) for the optional ros/ adapter and the CLI's bag
# input. Sets AJAR_HAVE_ROS, AJAR_ROS_INCLUDE_DIRS, AJAR_ROS_LIBRARIES.
#
# By name, not through the packages' catkin configs (see ros/CMakeLists.txt for why). The list is
# what the adapter calls directly: roscpp (node handle, publishers), its serialisation and time,
# rosconsole (ROS_INFO), message_filters (synchronisers), rosbag_storage (bag files; its headers
# inline class_loader and console_bridge calls), cv_bridge.
set(AJAR_HAVE_ROS OFF)
set(AJAR_ROS_INCLUDE_DIRS "")
set(AJAR_ROS_LIBRARIES "")
if(AJAR_BUILD_ROS AND (AJAR_SANITIZE OR AJAR_BUILD_FUZZ OR NOT BUILD_SHARED_LIBS))
  # Debian's ROS libraries are not instrumented; a sanitizer build would report their leaks.
  message(STATUS "ajar: ROS adapter off in a sanitizer, fuzz or static build")
elseif(AJAR_BUILD_ROS)
  find_path(AJAR_ROS_ROSCPP_INCLUDE ros/ros.h)
  find_path(AJAR_ROS_XMLRPC_INCLUDE XmlRpcValue.h PATH_SUFFIXES xmlrpcpp)
  # rosbag/bag.h includes pluginlib's headers and theirs (class_loader, rcutils, rcpputils,
  # ament_index_cpp), which Debian keeps one level down, in the ROS 2 layout /usr/include/<pkg>/<pkg>.
  set(AJAR_ROS_NESTED_INCLUDES "")
  foreach(p pluginlib class_loader rcutils rcpputils ament_index_cpp)
    find_path(AJAR_ROS_NESTED_${p} ${p} PATH_SUFFIXES ${p} NO_DEFAULT_PATH PATHS /usr/include /usr/local/include)
    if(AJAR_ROS_NESTED_${p} AND EXISTS ${AJAR_ROS_NESTED_${p}}/${p})
      list(APPEND AJAR_ROS_NESTED_INCLUDES ${AJAR_ROS_NESTED_${p}})
    endif()
  endforeach()
  find_path(AJAR_ROS_PLUGINLIB_INCLUDE pluginlib/class_loader.hpp PATH_SUFFIXES pluginlib)
  set(_missing "")
  foreach(h rosbag/bag.h cv_bridge/cv_bridge.h message_filters/synchronizer.h sensor_msgs/Image.h
            geometry_msgs/PoseWithCovarianceStamped.h visualization_msgs/MarkerArray.h std_msgs/String.h)
    string(MAKE_C_IDENTIFIER ${h} _id)
    find_path(AJAR_ROS_H_${_id} ${h})
    if(NOT AJAR_ROS_H_${_id})
      list(APPEND _missing ${h})
    endif()
  endforeach()
  foreach(l roscpp roscpp_serialization rostime cpp_common rosconsole xmlrpcpp message_filters rosbag_storage class_loader
            console_bridge cv_bridge
            boost_system boost_thread)
    find_library(AJAR_ROS_LIB_${l} ${l})
    if(AJAR_ROS_LIB_${l})
      list(APPEND AJAR_ROS_LIBRARIES ${AJAR_ROS_LIB_${l}})
    else()
      list(APPEND _missing lib${l})
    endif()
  endforeach()
  if(NOT AJAR_ROS_ROSCPP_INCLUDE)
    list(APPEND _missing ros/ros.h)
  endif()
  if(NOT AJAR_ROS_XMLRPC_INCLUDE)
    list(APPEND _missing xmlrpcpp/XmlRpcValue.h)
  endif()
  if(NOT AJAR_ROS_PLUGINLIB_INCLUDE)
    list(APPEND _missing pluginlib/class_loader.hpp)
  endif()
  if(_missing)
    message(STATUS "ajar: ROS adapter off: not found: ${_missing} (scripts/install-deps installs ROS 1 from Debian)")
  else()
    set(AJAR_HAVE_ROS ON)
    set(AJAR_ROS_INCLUDE_DIRS ${AJAR_ROS_ROSCPP_INCLUDE} ${AJAR_ROS_XMLRPC_INCLUDE} ${AJAR_ROS_NESTED_INCLUDES})
    message(STATUS "ajar: ROS 1 adapter on (ros/, ajar_ros_node, bag input)")
  endif()
endif()
