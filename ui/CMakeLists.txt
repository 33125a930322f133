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
    thumbnail_model.cpp
    gui_bench.cpp)
target_include_directories(skin_ui PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(skin_ui PUBLIC skin_core skin_bench skin_hardware skin_resources Qt6::Widgets PRIVATE skin_project_options)
