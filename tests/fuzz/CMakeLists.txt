# libFuzzer targets (SKIN_FUZZ, the asan preset): one executable per parser, linked with
# -fsanitize=fuzzer over the project's coverage-instrumented libraries. Each is also a CTest test
# that runs its seed corpus (corpus/NAME) and every input that once crashed it (regressions/NAME)
# once; scripts/fuzz.sh fuzzes each for a bounded time, listed in fuzz_targets.txt.
set(_list "${CMAKE_CURRENT_BINARY_DIR}/fuzz_targets.txt")
file(WRITE "${_list}" "")

function(skin_add_fuzzer name)
  # MAX_LEN: the longest input scripts/fuzz.sh generates (a little above the largest seed).
  cmake_parse_arguments(F "" "MAX_LEN" "SOURCES;LIBS;DEFINITIONS" ${ARGN})
  set(exe fuzz_${name})
  add_executable(${exe} ${F_SOURCES})
  target_link_libraries(${exe} PRIVATE ${F_LIBS} skin_project_options)
  target_include_directories(${exe} PRIVATE "${PROJECT_SOURCE_DIR}")
  target_compile_definitions(${exe} PRIVATE ${F_DEFINITIONS})
  target_link_options(${exe} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${exe} PROPERTIES AUTOMOC OFF)  # no Qt objects (tests/ turns it on)
  file(GLOB inputs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}/*"
       "${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name}/*")
  if(NOT inputs)
    # Without file arguments libFuzzer would fuzz forever instead of replaying.
    message(FATAL_ERROR "tests/fuzz/corpus/${name} has no seed inputs")
  endif()
  # Given files, a libFuzzer binary runs each once and fails on the first crash or report.
  add_test(NAME ${exe} COMMAND ${exe} ${inputs})
  set_tests_properties(${exe} PROPERTIES TIMEOUT 300 LABELS fuzz)
  if(NOT F_MAX_LEN)
    set(F_MAX_LEN 4096)
  endif()
  file(APPEND "${_list}" "${name} ${CMAKE_CURRENT_BINARY_DIR}/${exe} ${F_MAX_LEN}\n")
endfunction()

skin_add_fuzzer(lut SOURCES fuzz_lut.cpp LIBS skin_core MAX_LEN 8192)
skin_add_fuzzer(kdtree SOURCES fuzz_kdtree.cpp LIBS skin_core MAX_LEN 4096)
skin_add_fuzzer(skinnn SOURCES fuzz_skinnn.cpp LIBS skin_core MAX_LEN 32768)
skin_add_fuzzer(rig_profile SOURCES fuzz_rig_profile.cpp LIBS skin_core)
skin_add_fuzzer(model_config SOURCES fuzz_model_config.cpp LIBS skin_core)
skin_add_fuzzer(scene SOURCES fuzz_scene.cpp LIBS skin_core MAX_LEN 8192)
skin_add_fuzzer(map_bundle SOURCES fuzz_map_bundle.cpp LIBS skin_core)
skin_add_fuzzer(chart_series SOURCES fuzz_chart_series.cpp LIBS skin_core MAX_LEN 8192)
skin_add_fuzzer(chart_csv SOURCES fuzz_chart_csv.cpp LIBS skin_core)
skin_add_fuzzer(colormap_csv SOURCES fuzz_colormap_csv.cpp LIBS skin_core)
skin_add_fuzzer(spectral_table SOURCES fuzz_spectral_table.cpp LIBS skin_core MAX_LEN 8192)
skin_add_fuzzer(obj SOURCES fuzz_obj.cpp LIBS skin_core)
skin_add_fuzzer(profile_cache SOURCES fuzz_profile_cache.cpp LIBS skin_render)
skin_add_fuzzer(antera_height SOURCES fuzz_antera_height.cpp LIBS skin_core)
skin_add_fuzzer(capture_session SOURCES fuzz_capture_session.cpp LIBS skin_hardware)
skin_add_fuzzer(capture_journal SOURCES fuzz_capture_session.cpp LIBS skin_hardware
                DEFINITIONS SKIN_FUZZ_JOURNAL)
skin_add_fuzzer(capture_preset SOURCES fuzz_capture_preset.cpp LIBS skin_hardware)
skin_add_fuzzer(camera_names SOURCES fuzz_camera_names.cpp LIBS skin_hardware)
skin_add_fuzzer(emulator_announcement SOURCES fuzz_emulator_announcement.cpp LIBS skin_hardware)
skin_add_fuzzer(ptpip SOURCES fuzz_ptpip.cpp LIBS skin_emulators)
skin_add_fuzzer(fault_specs SOURCES fuzz_fault_specs.cpp LIBS skin_emulators)
skin_add_fuzzer(led_protocol SOURCES fuzz_led_protocol.cpp LIBS skin_led_protocol MAX_LEN 2048)
skin_add_fuzzer(batch_plan SOURCES fuzz_batch_plan.cpp LIBS skin_batch MAX_LEN 8192)
skin_add_fuzzer(batch_record SOURCES fuzz_batch_plan.cpp LIBS skin_batch MAX_LEN 4096
                DEFINITIONS SKIN_FUZZ_RECORD)
