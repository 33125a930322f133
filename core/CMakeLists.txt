# core: plain C++20 with Eigen, OpenCV, OpenImageIO and nlohmann-json. No Qt, ever.
#
# One static library per folder, skin_<folder>. skin_core_module() declares a module's sources and
# the modules it may use; a module can only depend on modules declared before it, so the
# dependency graph is acyclic by construction (a cycle fails at configure time), and
# tests/test_modules checks that every `#include "core/X/..."` is declared here and that
# docs/architecture.md lists the same graph. skin_core links every production module.
set(SKIN_CORE_MODULES "" CACHE INTERNAL "")

function(skin_core_module name)
  cmake_parse_arguments(M "" "" "SOURCES;DEPENDS;LIBS" ${ARGN})
  set(deps)
  foreach(dep IN LISTS M_DEPENDS)
    if(NOT TARGET skin_${dep})
      message(FATAL_ERROR "core/${name} depends on '${dep}', which is not a module declared before it")
    endif()
    list(APPEND deps skin_${dep})
  endforeach()
  add_library(skin_${name} STATIC ${M_SOURCES})
  target_include_directories(skin_${name} PUBLIC "${PROJECT_SOURCE_DIR}")
  target_link_libraries(skin_${name} PUBLIC ${deps} ${M_LIBS} PRIVATE skin_project_options)
  set_property(GLOBAL APPEND PROPERTY SKIN_CORE_MODULE_GRAPH "${name}:${M_DEPENDS}")
endfunction()

skin_core_module(util
    SOURCES util/error.cpp util/sha256.cpp util/atomic_file.cpp util/parse.cpp util/file_read.cpp
            util/json_io.cpp util/memory.cpp
    LIBS nlohmann_json::nlohmann_json Eigen3::Eigen Threads::Threads)
# JSON_DIAGNOSTICS: nlohmann's errors name the JSON pointer of the offending value ("(/axes/betam)
# type must be array"), so every reader's error names the key; it changes the library's ABI
# namespace, so every target that sees nlohmann through the core gets it.
target_compile_definitions(skin_util PUBLIC SKIN_VERSION="${PROJECT_VERSION}" JSON_DIAGNOSTICS=1)
skin_core_module(jobs SOURCES jobs/job.cpp DEPENDS util)
skin_core_module(spectral
    SOURCES spectral/spectrum.cpp spectral/table_io.cpp spectral/registry.cpp
    DEPENDS util)
target_link_libraries(skin_spectral PRIVATE skin_resources)
skin_core_module(color
    SOURCES color/conversions.cpp color/cat.cpp color/colorimetry.cpp color/camera.cpp
            color/cct.cpp color/colormap.cpp
    DEPENDS spectral)
skin_core_module(skin
    SOURCES skin/diffusion.cpp skin/model_config.cpp skin/skin_model.cpp
    DEPENDS spectral jobs)
skin_core_module(rig SOURCES rig/rig_profile.cpp DEPENDS color)
skin_core_module(io
    SOURCES io/image_io.cpp io/map_bundle.cpp
    DEPENDS util
    LIBS OpenImageIO::OpenImageIO)
skin_core_module(lut SOURCES lut/lut.cpp lut/gamut.cpp DEPENDS skin rig jobs)
skin_core_module(maps SOURCES maps/pixels.cpp maps/maps_ops.cpp DEPENDS io skin rig jobs)
skin_core_module(calib
    SOURCES calib/calibration.cpp calib/chart.cpp calib/response.cpp calib/metamer.cpp
            calib/illuminant.cpp
    DEPENDS io rig jobs
    LIBS ${OpenCV_LIBS})
skin_core_module(nn SOURCES nn/mlp.cpp nn/train.cpp nn/cascade.cpp DEPENDS calib lut maps)
skin_core_module(fit
    SOURCES fit/accuracy.cpp fit/kdtree_io.cpp fit/lut_search.cpp fit/isolation.cpp fit/refine.cpp fit/interp_refine.cpp fit/denoise.cpp fit/fit.cpp
            fit/antera.cpp
    DEPENDS nn
    LIBS nanoflann::nanoflann ${OpenCV_LIBS})
skin_core_module(render
    SOURCES render/mesh_obj.cpp render/texture_bake.cpp render/view_raster.cpp render/mesh_bvh.cpp
            render/profile_table.cpp render/spectral_profiles.cpp render/render_options.cpp
            render/profile_cache.cpp render/profile_store.cpp
            render/specular.cpp render/renderer.cpp render/lighting.cpp
            render/scattering.cpp render/specular_layer.cpp render/albedo_table.cpp
    DEPENDS maps lut
    LIBS ${OpenCV_LIBS})
skin_core_module(sim
    SOURCES sim/capture.cpp sim/subject.cpp sim/scene.cpp sim/simulate.cpp sim/effects.cpp
            sim/sim_output.cpp
    DEPENDS render
    LIBS ${OpenCV_LIBS})

# The user workflows, once, below both front ends: each takes an options struct and a JobContext
# and returns a result that the CLI's JSON and the GUI's views are built from.
skin_core_module(workflows
    SOURCES workflows/inputs.cpp
    DEPENDS sim fit calib)
target_sources(skin_workflows PRIVATE workflows/calibrate_workflow.cpp workflows/nn_workflow.cpp)
target_sources(skin_workflows PRIVATE workflows/fit_workflow.cpp workflows/antera_workflow.cpp workflows/maps_workflow.cpp)
target_sources(skin_workflows PRIVATE workflows/render_workflow.cpp workflows/simulate_workflow.cpp)
target_sources(skin_workflows PRIVATE workflows/shot_metadata.cpp)

# Every production module; front ends and tests link this.
add_library(skin_core INTERFACE)
target_link_libraries(skin_core INTERFACE skin_util skin_jobs skin_spectral skin_color skin_skin
    skin_rig skin_io skin_lut skin_maps skin_calib skin_nn skin_fit skin_render skin_sim
    skin_workflows)

# The bench cases: linked by the executable and the tests only.
skin_core_module(bench
    SOURCES bench/bench.cpp bench/color_cases.cpp bench/model_cases.cpp bench/fit_cases.cpp
            bench/sim_cases.cpp bench/calib_cases.cpp bench/nn_cases.cpp bench/render_cases.cpp
            bench/profile_cases.cpp bench/render_support.cpp bench/frontier_cases.cpp
            bench/fit_pairs.cpp bench/frontier_plot.cpp
    DEPENDS sim fit calib)
