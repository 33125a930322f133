# The hardware libraries. May use Qt Core, never Widgets.
#   skin_led_protocol   plain C++: the LED protocol and the reference firmware logic (the fuzz
#                       target builds it without Qt)
#   skin_hardware       production: LED controller and transports, the camera rig (libgphoto2),
#                       capture presets, sessions and the rig connection
#   skin_emulators      the LED and camera emulators (pty, PTP/IP, the emulated rig); linked only
#                       by the executable and the tests, which register the emulated rig with
#                       the rig connection (camera::registerEmulatorRig)
#   skin_hardware_bench the hardware bench cases, over the emulators
#   skin_batch          batch plans over capture sessions and simulation folders, the local
#                       runner and Slurm job arrays (plain C++ and POSIX processes)
add_library(skin_led_protocol STATIC
    led/protocol.cpp led/protocol.h
    led/firmware.cpp led/firmware.h)
target_include_directories(skin_led_protocol PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(skin_led_protocol PUBLIC skin_core PRIVATE skin_project_options)

add_library(skin_hardware STATIC
    runtime_info.cpp runtime_info.h
    led/led_controller.cpp led/led_controller.h
    led/transport.cpp led/transport.h
    led/serial_transport.cpp led/serial_transport.h
    led/usb_transport.cpp led/usb_transport.h
    led/sphere_presets.cpp led/sphere_presets.h
    camera/gphoto.cpp camera/gphoto.h
    camera/camera_names.cpp
    camera/camera_worker.cpp camera/camera_worker.h
    camera/camera_io.cpp
    camera/camera_rig.cpp camera/camera_rig.h
    capture/rig_connection.cpp capture/rig_connection.h
    capture/sphere_lights.cpp capture/sphere_lights.h
    capture/capture_preset.cpp capture/capture_preset.h
    capture/journal.cpp capture/journal.h
    capture/session_state.cpp capture/session_state.h
    capture/exposure.cpp capture/exposure.h
    capture/capture_session.cpp capture/capture_session.h
    capture/session_reading.cpp)
set_target_properties(skin_hardware PROPERTIES AUTOMOC ON)
target_include_directories(skin_hardware PUBLIC "${PROJECT_SOURCE_DIR}")
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0>=1.0.26)
pkg_check_modules(GPHOTO2 REQUIRED IMPORTED_TARGET libgphoto2>=2.5.30)
target_link_libraries(skin_hardware PUBLIC skin_core skin_led_protocol Qt6::Core Qt6::SerialPort
                      PRIVATE PkgConfig::LIBUSB PkgConfig::GPHOTO2 skin_project_options)

add_library(skin_emulators STATIC
    led/pty_emulator.cpp led/pty_emulator.h
    camera/ptp.cpp camera/ptp.h
    camera/emulated_camera.cpp camera/emulated_camera.h
    camera/emulated_camera_ptp.cpp camera/emulated_camera_codes.h
    camera/ptpip_server.cpp camera/ptpip_server.h
    camera/emulator_scene.cpp camera/emulator_scene.h
    camera/emulator_rig.cpp camera/emulator_rig.h)
target_include_directories(skin_emulators PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(skin_emulators PUBLIC skin_hardware skin_led_protocol skin_core
                      PRIVATE skin_project_options)

add_library(skin_hardware_bench STATIC
    led/led_bench.cpp led/led_bench.h
    camera/camera_bench.cpp camera/camera_bench.h
    capture/capture_bench.cpp capture/capture_bench.h
    batch/batch_bench.cpp batch/batch_bench.h)
target_include_directories(skin_hardware_bench PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(skin_hardware_bench PUBLIC skin_emulators skin_hardware skin_batch skin_bench
                      PRIVATE skin_project_options)

add_library(skin_batch STATIC
    batch/batch_plan.cpp batch/batch_plan.h
    batch/batch_sessions.cpp
    batch/batch_unit.cpp batch/batch_unit.h
    batch/batch_run.cpp batch/batch_run.h
    batch/batch_slurm.cpp batch/batch_slurm.h
    batch/process.cpp batch/process.h)
target_include_directories(skin_batch PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(skin_batch PUBLIC skin_hardware skin_core PRIVATE skin_project_options)
