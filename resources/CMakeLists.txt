# Compiles the shipped tables into the binary (no Qt resource system: core must not link Qt).
# Paths are relative to the project root and are the lookup keys in the binary.
set(SKIN_RESOURCE_FILES
    NOTICE
    resources/spectra/camera_ssf_canon_rawtoaces.csv
    resources/spectra/cie1931_2deg_cmf_5nm.csv
    resources/spectra/cie1964_10deg_cmf_5nm.csv
    resources/spectra/cie_daylight_basis_S0_S1_S2_5nm.csv
    resources/spectra/cie_illuminants_5nm.csv
    resources/spectra/cie_led_illuminants_5nm.csv
    resources/spectra/colorchecker_ohta_reflectance.csv
    resources/spectra/colorchecker_xrite_lab_d50.csv
    resources/spectra/hemoglobin_prahl_molar_extinction.csv
    resources/spectra/melanin_eumelanin_omlc_sarna_swartz.csv
    resources/spectra/melanin_pheomelanin_omlc_sarna_swartz.csv)

set(_inputs)
foreach(f IN LISTS SKIN_RESOURCE_FILES)
  list(APPEND _inputs "${PROJECT_SOURCE_DIR}/${f}")
endforeach()
set(_out "${CMAKE_CURRENT_BINARY_DIR}/embedded_resources.cpp")
add_custom_command(
  OUTPUT "${_out}"
  COMMAND "${CMAKE_COMMAND}" "-DOUTPUT=${_out}" "-DBASE=${PROJECT_SOURCE_DIR}"
          "-DFILES=${SKIN_RESOURCE_FILES}" -P "${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake"
  DEPENDS ${_inputs} "${CMAKE_CURRENT_SOURCE_DIR}/embed.cmake"
  COMMENT "Embedding spectral resources"
  VERBATIM)

add_library(skin_resources STATIC "${_out}" embedded_resources.h)
target_include_directories(skin_resources PUBLIC "${PROJECT_SOURCE_DIR}")
target_compile_features(skin_resources PUBLIC cxx_std_20)
