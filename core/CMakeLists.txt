# skin_core: plain C++20 with Eigen, OpenCV, OpenImageIO and nlohmann-json. No Qt, ever.
add_library(skin_core STATIC
    util/error.cpp
    util/sha256.cpp
    util/atomic_file.cpp
    util/parse.cpp
    util/file_read.cpp
    util/json_io.cpp
    util/memory.cpp
    jobs/job.cpp
    spectral/spectrum.cpp
    spectral/table_io.cpp
    spectral/registry.cpp
    color/conversions.cpp
    color/cat.cpp
    color/colorimetry.cpp
    color/camera.cpp
    color/cct.cpp
    color/colormap.cpp
    skin/diffusion.cpp
    skin/model_config.cpp
    skin/skin_model.cpp
    rig/rig_profile.cpp
    calib/calibration.cpp
    calib/chart.cpp
    calib/response.cpp
    calib/metamer.cpp
    calib/illuminant.cpp
    nn/mlp.cpp
    nn/train.cpp
    nn/cascade.cpp
    lut/lut.cpp
    lut/gamut.cpp
    io/image_io.cpp
    io/map_bundle.cpp
    fit/kdtree_io.cpp
    fit/lut_search.cpp
    fit/pixels.cpp
    fit/isolation.cpp
    fit/fit.cpp
    fit/maps_ops.cpp
    fit/antera.cpp
    sim/capture.cpp
    sim/subject.cpp
    sim/scene.cpp
    sim/render.cpp
    render/mesh.cpp
    render/profile_table.cpp
    render/render.cpp
    bench/bench.cpp
    bench/color_cases.cpp
    bench/model_cases.cpp
    bench/fit_cases.cpp
    bench/sim_cases.cpp
    bench/calib_cases.cpp
    bench/nn_cases.cpp
    bench/render_cases.cpp)
target_include_directories(skin_core PUBLIC "${PROJECT_SOURCE_DIR}")
# JSON_DIAGNOSTICS: nlohmann's errors name the JSON pointer of the offending value ("(/axes/betam)
# type must be array"), so every reader's error names the key; it changes the library's ABI
# namespace, so every target that sees nlohmann through skin_core gets it.
target_compile_definitions(skin_core PUBLIC SKIN_VERSION="${PROJECT_VERSION}" JSON_DIAGNOSTICS=1)
target_link_libraries(skin_core
    PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json nanoflann::nanoflann ${OpenCV_LIBS} OpenImageIO::OpenImageIO
           Threads::Threads
    PRIVATE skin_resources skin_project_options)
