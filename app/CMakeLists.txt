add_library(skin_cli STATIC
    cli/command.cpp
    cli/color_commands.cpp
    cli/spectrum_commands.cpp
    cli/bench_commands.cpp
    cli/model_commands.cpp
    cli/fit_commands.cpp
    cli/led_commands.cpp
    cli/sim_commands.cpp
    cli/calib_commands.cpp
    cli/nn_commands.cpp
    cli/camera_commands.cpp
    cli/capture_commands.cpp
    cli/batch_commands.cpp
    cli/render_commands.cpp
    cli/rig_args.h
    cli/gui_commands.cpp
    cli/progress.cpp)
target_include_directories(skin_cli PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(skin_cli PUBLIC skin_core skin_workflows skin_bench skin_hardware skin_batch skin_emulators
                      skin_hardware_bench skin_ui skin_ui_bench PRIVATE skin_project_options)

add_executable(skinstudio main.cpp)
target_link_libraries(skinstudio PRIVATE skin_cli skin_project_options)
install(TARGETS skinstudio RUNTIME DESTINATION "${CMAKE_INSTALL_BINDIR}")
