# One Qt Test executable per area, registered with CTest.
set(CMAKE_AUTOMOC ON)
find_package(Qt6 REQUIRED COMPONENTS Test)

function(skin_add_test name)
  # WRAPPER: a program the test runs under (umockdev-wrapper for the USB tests).
  cmake_parse_arguments(T "" "WRAPPER" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE Qt6::Test ${T_LIBS} skin_project_options)
  target_include_directories(${name} PRIVATE "${PROJECT_SOURCE_DIR}")
  target_compile_definitions(${name} PRIVATE
      SKIN_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      SKINSTUDIO_BIN="$<TARGET_FILE:skinstudio>")
  add_test(NAME ${name} COMMAND ${T_WRAPPER} $<TARGET_FILE:${name}>)
  # The LUTs and search trees a test builds into "the user cache" go to the build tree's own
  # folder, never the user's ~/.cache; tests that check the cache set a folder of their own.
  set_tests_properties(${name} PROPERTIES
      ENVIRONMENT "QT_QPA_PLATFORM=offscreen;XDG_CACHE_HOME=${CMAKE_CURRENT_BINARY_DIR}/cache"
      TIMEOUT 300)
endfunction()

skin_add_test(test_color SOURCES test_color.cpp LIBS skin_core)
skin_add_test(test_sha256 SOURCES test_sha256.cpp LIBS Qt6::Core skin_core)
skin_add_test(test_bench SOURCES test_bench.cpp LIBS skin_bench)
skin_add_test(test_cat SOURCES test_cat.cpp LIBS skin_core)
skin_add_test(test_spectral SOURCES test_spectral.cpp LIBS skin_core)
skin_add_test(test_colorimetry SOURCES test_colorimetry.cpp LIBS skin_core)
skin_add_test(test_jobs SOURCES test_jobs.cpp LIBS skin_core)
skin_add_test(test_docs SOURCES test_docs.cpp LIBS Qt6::Core)
skin_add_test(test_modules SOURCES test_modules.cpp LIBS Qt6::Core)
skin_add_test(test_cli SOURCES test_cli.cpp LIBS Qt6::Core skin_core)
add_dependencies(test_cli skinstudio)
# About five minutes under the sanitizers beside the other tests: room for a slower machine.
set_tests_properties(test_cli PROPERTIES TIMEOUT 900)
# Every command's --help, the man page and the renders run the real binary: over 300 s under
# the sanitizers.
set_tests_properties(test_cli PROPERTIES TIMEOUT 900)
skin_add_test(test_ui SOURCES test_ui.cpp LIBS skin_ui)
skin_add_test(test_gui SOURCES test_gui.cpp LIBS skin_ui)
# Three simulated demos, fits and LUT builds: several minutes under the sanitizers.
set_tests_properties(test_gui PROPERTIES TIMEOUT 900)
add_dependencies(test_gui skinstudio)
skin_add_test(test_gui_capture SOURCES test_gui_capture.cpp LIBS skin_ui skin_emulators)
set_tests_properties(test_gui_capture PROPERTIES TIMEOUT 900)
add_dependencies(test_gui_capture skinstudio)
skin_add_test(test_gui_fit_metadata SOURCES test_gui_fit_metadata.cpp LIBS skin_ui)
skin_add_test(test_gui_render SOURCES test_gui_render.cpp LIBS skin_ui)
set_tests_properties(test_gui_render PROPERTIES TIMEOUT 900)
add_dependencies(test_gui_render skinstudio)
skin_add_test(test_lut SOURCES test_lut.cpp LIBS skin_core)
skin_add_test(test_hostile_cli SOURCES test_hostile_cli.cpp LIBS skin_core)
add_dependencies(test_hostile_cli skinstudio)
skin_add_test(test_skin_model SOURCES test_skin_model.cpp LIBS skin_core)
skin_add_test(test_fit SOURCES test_fit.cpp LIBS skin_core)
skin_add_test(test_interp_refine SOURCES test_interp_refine.cpp LIBS skin_core)
skin_add_test(test_fit_spatial SOURCES test_fit_spatial.cpp LIBS skin_core)
skin_add_test(test_workflows_fit SOURCES test_workflows_fit.cpp LIBS skin_core)
skin_add_test(test_fit_metadata SOURCES test_fit_metadata.cpp LIBS Qt6::Core skin_core)
add_dependencies(test_fit_metadata skinstudio)
skin_add_test(test_led SOURCES test_led.cpp LIBS skin_emulators)
add_dependencies(test_led skinstudio)
# The libusb path runs inside a umockdev testbed, which needs umockdev-wrapper's preload (the asan
# test preset lets the preload come before the sanitizer runtime).
find_package(PkgConfig REQUIRED)
pkg_check_modules(UMOCKDEV REQUIRED IMPORTED_TARGET umockdev-1.0)
find_program(UMOCKDEV_WRAPPER umockdev-wrapper REQUIRED)
skin_add_test(test_led_usb SOURCES test_led_usb.cpp LIBS skin_emulators PkgConfig::UMOCKDEV
              WRAPPER ${UMOCKDEV_WRAPPER})
skin_add_test(test_sim SOURCES test_sim.cpp LIBS skin_core)
skin_add_test(test_subject SOURCES test_subject.cpp LIBS skin_core)
skin_add_test(test_render SOURCES test_render.cpp LIBS skin_core)
skin_add_test(test_profiles SOURCES test_profiles.cpp LIBS skin_render)
skin_add_test(test_render_mesh SOURCES test_render_mesh.cpp LIBS skin_core)
skin_add_test(test_calib SOURCES test_calib.cpp LIBS skin_core)
skin_add_test(test_nn SOURCES test_nn.cpp LIBS skin_core)
skin_add_test(test_camera SOURCES test_camera.cpp LIBS skin_emulators)
add_dependencies(test_camera skinstudio)
skin_add_test(test_capture SOURCES test_capture.cpp LIBS skin_emulators)
add_dependencies(test_capture skinstudio)
skin_add_test(test_batch SOURCES test_batch.cpp LIBS Qt6::Core skin_batch)
add_dependencies(test_batch skinstudio)
# Each case runs the binary a few dozen times: about a minute, three under the sanitizers.
set_tests_properties(test_batch PROPERTIES TIMEOUT 600)
# A private single-node Slurm cluster (tests/slurm/cluster.sh), started and stopped by the test.
skin_add_test(test_slurm SOURCES test_slurm.cpp LIBS Qt6::Core skin_batch)
add_dependencies(test_slurm skinstudio)
set_tests_properties(test_slurm PROPERTIES TIMEOUT 600)
target_compile_definitions(test_slurm PRIVATE
    SKIN_CLUSTER_SCRIPT="${PROJECT_SOURCE_DIR}/tests/slurm/cluster.sh")
skin_add_test(test_camera_usb SOURCES test_camera_usb.cpp LIBS skin_emulators PkgConfig::UMOCKDEV
              WRAPPER ${UMOCKDEV_WRAPPER})

# The libFuzzer targets and their corpus replays (the asan preset).
if(SKIN_FUZZ)
  add_subdirectory(fuzz)
endif()

# The Debian package: built with CPack from this tree, unpacked and run. Release builds only: a
# package of a sanitizer build is not one anybody installs, and its binary needs the sanitizer
# runtime's options.
if(SKIN_PACKAGING AND NOT SKIN_SANITIZE)
  find_program(DESKTOP_FILE_VALIDATE desktop-file-validate REQUIRED)
  find_program(APPSTREAMCLI appstreamcli REQUIRED)
  find_program(UPDATE_MIME_DATABASE update-mime-database REQUIRED)
  find_program(GIO gio REQUIRED)
  find_program(LINTIAN lintian REQUIRED)
  skin_add_test(test_package SOURCES test_package.cpp LIBS skin_hardware Qt6::Gui)
  target_compile_definitions(test_package PRIVATE
      SKIN_BINARY_DIR="${PROJECT_BINARY_DIR}" SKIN_CPACK="${CMAKE_CPACK_COMMAND}"
      SKIN_CMAKE="${CMAKE_COMMAND}")
  add_dependencies(test_package skinstudio skin_desktop_files)
  set_tests_properties(test_package PROPERTIES TIMEOUT 600)
endif()

# The hard-case table (docs/hard-cases.md): each area's cases in a file of its own.
skin_add_test(test_hard_cases
              SOURCES test_hard_cases.cpp hard_cases/support.cpp hard_cases/model_cases.cpp
                      hard_cases/color_cases.cpp hard_cases/fit_cases.cpp
                      hard_cases/calib_cases.cpp hard_cases/reader_cases.cpp
              LIBS skin_hardware)
# Some rows run the real binary (SKINSTUDIO_BIN).
add_dependencies(test_hard_cases skinstudio)
