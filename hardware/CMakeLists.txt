# skin_hardware: LED controller, cameras, capture sessions. May use Qt Core, never Widgets.
add_library(skin_hardware STATIC runtime_info.cpp runtime_info.h)
target_include_directories(skin_hardware PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(skin_hardware PUBLIC skin_core Qt6::Core PRIVATE skin_project_options)
