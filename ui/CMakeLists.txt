# skin_ui: Qt Widgets over core and hardware.
set(CMAKE_AUTOMOC ON)
add_library(skin_ui STATIC
    about_dialog.cpp
    job_queue.cpp
    file_field.cpp
    image_view.cpp
    map_render.cpp
    session.cpp
    fit_workspace.cpp
    inspect_workspace.cpp
    compare_workspace.cpp
    antera_workspace.cpp
    calibration_workspace.cpp
    capture_workspace.cpp
    capture_sessions.cpp
    capture_tiles.cpp
    render_workspace.cpp
    main_window.cpp
    thumbnail_model.cpp)
target_include_directories(skin_ui PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(skin_ui PUBLIC skin_core skin_workflows skin_hardware skin_resources Qt6::Widgets
                      PRIVATE skin_project_options)
# The GUI's bench case (event-loop latency): linked by the executable only.
add_library(skin_ui_bench STATIC gui_bench.cpp)
target_link_libraries(skin_ui_bench PUBLIC skin_ui skin_bench PRIVATE skin_project_options)
