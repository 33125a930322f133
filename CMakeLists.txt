cmake_minimum_required(VERSION 3.25)
project(skinstudio VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Practical spectral skin measurement and reconstruction")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SKIN_WARNINGS_AS_ERRORS "Treat compiler warnings as errors" OFF)
option(SKIN_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SKIN_BUILD_TESTS "Build the test executables" ON)
option(SKIN_FUZZ "Instrument for libFuzzer (clang) and build the fuzz targets in tests/fuzz" OFF)
option(SKIN_PACKAGING "Desktop integration files, the man page and the Debian package" ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

# Project-wide warning and sanitizer flags live on an interface target so that
# third-party code (none is vendored) is never affected.
add_library(skin_project_options INTERFACE)
target_compile_options(skin_project_options INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                                                      -Wnon-virtual-dtor -Wconversion-null)
# GCC 12 reports false -Wrestrict errors inside libstdc++ for std::string concatenation at -O2
# and above (GCC bug 105329); the warning stays on for other compilers.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(skin_project_options INTERFACE -Wno-restrict)
  # Likewise false -Warray-bounds errors inside libstdc++'s red-black tree once nlohmann-json keeps
  # parent pointers (JSON_DIAGNOSTICS, see core/CMakeLists.txt), seen with GCC 12.2 at -O2 and above.
  target_compile_options(skin_project_options INTERFACE -Wno-array-bounds)
endif()
if(SKIN_WARNINGS_AS_ERRORS)
  target_compile_options(skin_project_options INTERFACE -Werror)
endif()
if(SKIN_SANITIZE)
  target_compile_options(skin_project_options INTERFACE -fsanitize=address,undefined
                                                        -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(skin_project_options INTERFACE -fsanitize=address,undefined)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # GCC 12 reports false maybe-uninitialized warnings inside libstdc++'s <regex> when built
    # with the sanitizers; the release preset keeps the warning.
    target_compile_options(skin_project_options INTERFACE -Wno-maybe-uninitialized)
  endif()
endif()
if(SKIN_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SKIN_FUZZ needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  # Coverage instrumentation for all project code; only the fuzz targets link libFuzzer's main
  # (-fsanitize=fuzzer), so the same build also runs the ordinary tests.
  target_compile_options(skin_project_options INTERFACE -fsanitize=fuzzer-no-link)
endif()

include(GNUInstallDirs)

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc mcc)
find_package(OpenImageIO 2.4 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(nanoflann 1.4 REQUIRED)
find_package(Qt6 6.4 REQUIRED COMPONENTS Core Widgets Test SerialPort)

add_subdirectory(resources)
add_subdirectory(core)
add_subdirectory(hardware)
add_subdirectory(ui)
add_subdirectory(app)
if(SKIN_PACKAGING)
  add_subdirectory(packaging)
endif()

if(SKIN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
